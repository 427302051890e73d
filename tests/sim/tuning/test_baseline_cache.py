"""The baselines kept between studies: a hit gives what was computed, a changed input misses."""

from __future__ import annotations

import copy
import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from ikservo.controllers.placement import joint_plants
from ikservo.sim.planning.plan import Plan
from ikservo.sim.tuning import baseline_cache
from ikservo.sim.tuning.baseline_cache import baselines_key, cache_folder, cached_baselines
from ikservo.sim.tuning.baselines import Baselines
from ikservo.sim.tuning.study import plan_scenarios


@pytest.fixture(scope="module")
def plan() -> Plan:
    (p,) = plan_scenarios(("disturbance_pulse",), ())
    return p


def _plants(p: Plan) -> list:  # type: ignore[type-arg]
    return joint_plants(p.nominal, p.chain, p.q0, p.timeline.rates.servo_dt)


def test_a_hit_gives_what_was_computed(
    plan: Plan, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    first, cached = cached_baselines(plan, _plants(plan))
    assert not cached and len(list(cache_folder().glob("*.json"))) == 1
    second, cached = cached_baselines(plan, _plants(plan))
    assert cached
    assert json.dumps(second.as_dict()) == json.dumps(first.as_dict())  # NaN-safe, bit-exact
    again = plan_scenarios(("disturbance_pulse",), ())[0]  # planned anew: the same key
    assert baselines_key(again, _plants(again)) == baselines_key(plan, _plants(plan))


def test_a_changed_input_misses(
    plan: Plan, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    calls: list[Plan] = []
    fake = Baselines({}, {"j1": [{"stage": "kp"}]})

    def compute(p: Plan, plants: list) -> Baselines:  # type: ignore[type-arg]
        calls.append(p)
        return fake

    monkeypatch.setattr(baseline_cache, "compute_baselines", compute)
    cached_baselines(plan, _plants(plan))
    assert cached_baselines(plan, _plants(plan))[1] and len(calls) == 1
    moved = dataclasses.replace(plan, q0=plan.q0 + np.r_[1e-9, np.zeros(len(plan.q0) - 1)])
    (filtered,) = plan_scenarios(("disturbance_pulse",), ("servo.filter_tau=0.003",))
    model = copy.copy(plan.nominal)
    model.body_mass[2] *= 1.1  # the model alone (the plants passed are the plan's)
    heavier = dataclasses.replace(plan, nominal=model)
    keys = {baselines_key(p, _plants(plan)) for p in (plan, moved, filtered, heavier)}
    assert len(keys) == 4
    for p in (moved, filtered, heavier):
        got, cached = cached_baselines(p, _plants(plan))
        assert not cached and got is fake
    assert len(calls) == 4
    (cache_folder() / f"{baselines_key(plan, _plants(plan))}.json").write_text("{broken")
    assert not cached_baselines(plan, _plants(plan))[1] and len(calls) == 5  # read again
