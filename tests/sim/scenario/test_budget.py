"""Runs too big for the machine are refused before anything is allocated, with the figures."""

from __future__ import annotations

import resource

import pytest

from ikservo.models.errors import ConfigError, IkservoError
from ikservo.sim.scenario.budget import MAX_PHYSICS_STEPS, check_budget, estimate, memory_limit
from ikservo.sim.scenario.scenario import Scenario, load_scenario
from ikservo.sim.scenario.schema_paths import keys_of


def test_a_shipped_run_fits_and_its_estimate_grows_with_ticks_and_seeds() -> None:
    s = load_scenario("circle")
    check_budget(s, 1)
    one, eight = estimate(s, 1), estimate(s, 8)
    assert one.servo_ticks == round(s.total_time / 0.001) + 1 == one.physics_steps
    assert eight.physics_steps == 8 * one.physics_steps
    assert 1e6 < one.bytes < eight.bytes < 8 * one.bytes
    longer = estimate(load_scenario("circle", ["duration=62.12"]), 1)
    assert longer.bytes == pytest.approx(10 * one.bytes, rel=0.01)


@pytest.mark.parametrize(
    ("overrides", "nsim", "message"),
    [
        (["trajectory.duration=1e9"], 1, r"needs about [\d.]+ PB of memory .* limit of"),
        (["rates.physics_dt=1e-9"], 1, r"needs [\d,]+ physics steps .* limit of 1,000,000,000"),
        ([], 100_000, r"needs about [\d.]+ GB of memory .* 100,000 simulation"),
        ([], 10**40, r"needs about .* of memory"),
        (["rates.physics_dt=1e-9", "rates.servo_dt=1e-9"], 1, r"TB of memory"),
    ],
)
def test_sizes_that_ask_for_terabytes_are_refused_with_the_figure(
    overrides: list[str], nsim: int, message: str
) -> None:
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    with pytest.raises(ConfigError, match=message) as err:
        check_budget(load_scenario("circle", overrides), nsim)
    assert str(err.value).startswith(load_scenario("circle").source)
    assert "\n" not in str(err.value)
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before < 100_000  # [KiB]


@pytest.mark.parametrize("nsim", [0, -1, True, 2.0])
def test_a_number_of_simulations_is_a_positive_integer(nsim: int) -> None:
    with pytest.raises(ConfigError, match="--seeds: must be an integer >= 1"):
        check_budget(load_scenario("circle"), nsim)


# Keys in seconds for which a huge value is a valid (if odd) request, and why.
HUGE_IS_VALID = {
    "servo.filter_tau": "a slow derivative filter only mutes the D term",
    "disturbance[0].duration": "a wrench pulse may last past the run's end",
}


def test_every_time_key_set_huge_is_refused_by_the_schema_or_the_budget() -> None:
    """Generated from the schema: each key in seconds, set to 1e300 on a run that has it."""
    keys = [p for p, d, _ in keys_of(Scenario) if d.key.unit == "s"]
    assert {"duration", "trajectory.duration", "rates.physics_dt", "disturbance[0].time"} <= set(
        keys
    )
    for key in keys:
        if key in HUGE_IS_VALID:
            continue
        base = "disturbance_pulse" if key.startswith("disturbance") else "circle"
        with pytest.raises(IkservoError):  # disturbance[0] of disturbance_pulse is a wrench
            check_budget(load_scenario(base, [f"{key}=1e300"]), 1)


def test_the_limit_is_a_fraction_of_this_machines_memory() -> None:
    assert 2**28 < memory_limit() < 2**50
    assert MAX_PHYSICS_STEPS >= 10**8
