"""Bad arguments to every public entry point of the reach env: one line of its own, nothing done.

The cases are generated per entry point (``reset``'s seed and options, ``step``'s action,
``compute_reward``'s, ``compute_terminated``'s and ``compute_truncated``'s goals and info; the
single env and the vector env): each wrong type, dtype, shape and value of what the entry point
takes. Each must raise the env's own one-line ``ValueError`` naming the argument, what it got and
what is allowed, and leave the env as it was. Good variants (ints, float32, a list, values
outside [-1, 1]) must still be taken.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import ikservo  # noqa: F401  (registers ikservo/PumaReach-v0)
from ikservo.models.errors import ConfigError
from ikservo.sim.env import ENV_ID
from ikservo.sim.env.reach import PumaReachEnv
from ikservo.sim.env.vector import PumaReachVectorEnv

N = 2


def bad_arrays(shape: tuple[int, ...]) -> Iterator[tuple[str, Any]]:
    """Values that are not a finite real array of ``shape``: (label, value)."""
    size = int(np.prod(shape))
    good = np.zeros(shape)
    yield from (
        ("str", "abc"), ("digits", "1"), ("bytes", b"abc"), ("None", None), ("dict", {"a": 1}),
        ("object", object()), ("set", {1.0, 2.0}),
        ("str array", np.full(shape, "a")), ("bool array", np.zeros(shape, dtype=bool)),
        ("complex array", good + 1j), ("object array", good.astype(object)),
        ("datetime array", np.zeros(shape, dtype="datetime64[s]")),
        ("mixed list", [*good.ravel().tolist()[:-1], "a"]),
        ("ragged", [[0.0], [0.0, 0.0]]), ("scalar", 0.5), ("empty", []),
        ("transposed", good.reshape(*shape, 1)),
        ("one short", np.zeros(size - 1)), ("one more", np.zeros((*shape[:-1], shape[-1] + 1))),
    )  # fmt: skip
    if len(shape) == 1:
        yield "batched", good[None]
    else:
        yield "flat", good.ravel()
    for k in range(size):
        for label, v in (("nan", np.nan), ("inf", np.inf), ("-inf", -np.inf)):
            bad = good.copy().ravel()
            bad[k] = v
            yield f"{label}@{k}", bad.reshape(shape)


def good_arrays(shape: tuple[int, ...]) -> Iterator[Any]:
    """Values that must be taken: any real dtype, lists, out of [-1, 1] (clipped)."""
    yield from (
        np.zeros(shape, np.float32), np.zeros(shape, np.int64), np.zeros(shape).tolist(),
        np.full(shape, 7.0), np.full(shape, -3, np.int8), np.zeros(shape, np.uint8),
    )  # fmt: skip


@pytest.fixture(scope="module")
def single() -> PumaReachEnv:
    env = PumaReachEnv(reward_control_weight=0.1)
    env.reset(seed=0)
    return env


@pytest.fixture(scope="module")
def vector() -> PumaReachVectorEnv:
    env = PumaReachVectorEnv(N, reward_control_weight=0.1)
    env.reset(seed=0)
    return env


def _refused(call: Callable[[], Any], argument: str) -> str | None:
    """What is wrong with the refusal of ``call`` (None: one line of ours naming ``argument``)."""
    try:
        call()
    except ConfigError as exc:
        line = str(exc)
        if not line.startswith(f"{ENV_ID}: {argument}") or "\n" in line:
            return f"names something else: {line}"
        if "got " not in line or "allowed: " not in line:
            return f"does not say what it got and what is allowed: {line}"
        return None
    except Exception as exc:  # the failure is what the test reports
        return f"{type(exc).__name__}: {exc}"
    return "accepted"


def _state(env: PumaReachEnv | PumaReachVectorEnv) -> list[Any]:
    c = env.core
    return [c.q.copy(), c.qd.copy(), c.q_sp.copy(), c.T_cmd.copy(), c.goal.copy()]


def _unchanged(before: list[Any], env: PumaReachEnv | PumaReachVectorEnv) -> bool:
    return all(np.array_equal(a, b) for a, b in zip(before, _state(env), strict=True))


def _cases(single: PumaReachEnv, vector: PumaReachVectorEnv) -> Iterator[tuple[str, Any, str]]:
    """(case, the call, the argument it must name), for every entry point of both envs."""
    k = single.core.action_size
    for label, bad in bad_arrays((k,)):
        yield f"step {label}", lambda b=bad: single.step(b), "action"
    for label, bad in bad_arrays((N, k)):
        yield f"vector step {label}", lambda b=bad: vector.step(b), "actions"
    goal, info = single.core.goal[0].copy(), {"control_cost": 0.0}
    for env, batch in ((single, 4), (vector, N)):
        name = type(env).__name__
        goals = np.zeros((batch, 3))
        infos = [dict(info) for _ in range(batch)]
        for shape, g, i in (((3,), goal, info), ((batch, 3), goals, infos)):
            for label, bad in bad_arrays(shape):
                if label == "batched":  # a batch of one is a batch of goals
                    continue
                for f in ("compute_reward", "compute_terminated", "compute_truncated"):
                    call = getattr(env, f)
                    yield (
                        f"{name} {f} achieved {label}",
                        lambda b=bad, g=g, i=i, c=call: c(b, g, i),
                        "achieved_goal",
                    )
                    yield (
                        f"{name} {f} desired {label}",
                        lambda b=bad, g=g, i=i, c=call: c(g, b, i),
                        "desired_goal",
                    )
        for a, d in (
            (goal, goals), (goals, goal), (goals, goals[:-1]), (goals[:1], goals),
        ):  # fmt: skip
            yield (
                f"{name} mismatched {a.shape} {d.shape}",
                lambda a=a, d=d, e=env, i=infos: e.compute_reward(a, d, i),
                "desired_goal",
            )
        for label, bad_info in (
            ("str", "abc"), ("int", 5), ("list for one goal", [info]), ("no cost", {}),
            ("None", None), ("cost str", {"control_cost": "abc"}),
            ("cost nan", {"control_cost": float("nan")}), ("cost list", {"control_cost": [1, 2]}),
        ):  # fmt: skip
            yield (
                f"{name} info {label}",
                lambda b=bad_info, e=env: e.compute_reward(goal, goal, b),
                "info",
            )
        for label, bad_infos in (
            ("short", infos[:-1]), ("long", [*infos, info]), ("of str", ["a"] * batch),
            ("row without cost", [*infos[:-1], {}]), ("array of ints", np.zeros(batch)),
        ):  # fmt: skip
            yield (
                f"{name} infos {label}",
                lambda b=bad_infos, e=env, g=goals: e.compute_reward(g, g, b),
                "info",
            )
    for label, seed in (
        ("negative", -1), ("float", 1.5), ("str", "0"), ("bool", True), ("list", [0]),
        ("numpy float", np.float64(1.0)),
    ):  # fmt: skip
        yield f"reset seed {label}", lambda s=seed: single.reset(seed=s), "seed"
        if label != "list":
            yield f"vector reset seed {label}", lambda s=seed: vector.reset(seed=s), "seed"
    for label, seeds in (("short", [0]), ("long", [0, 1, 2]), ("bad row", [0, -1]), ("str", "01")):
        yield f"vector reset seeds {label}", lambda s=seeds: vector.reset(seed=s), "seed"
    for label, options in (("unknown", {"x": 1}), ("int", 5), ("str", "abc"), ("list", [1])):
        yield f"reset options {label}", lambda o=options: single.reset(options=o), "options"
        yield f"vector reset options {label}", lambda o=options: vector.reset(options=o), "options"
    yield (
        "reset reset_mask",
        lambda: single.reset(options={"reset_mask": np.ones(1, bool)}),
        ("options"),
    )
    for label, mask in (
        ("ints", np.ones(N, int)), ("short", np.ones(N - 1, bool)), ("None", None),
        ("2-d", np.ones((N, 1), bool)), ("str", "TT"),
    ):  # fmt: skip
        yield (
            f"reset_mask {label}",
            lambda m=mask: vector.reset(options={"reset_mask": m}),
            ("options['reset_mask']"),
        )


def test_every_bad_argument_is_one_line_of_the_envs_own_and_changes_nothing(
    single: PumaReachEnv, vector: PumaReachVectorEnv
) -> None:
    cases = list(_cases(single, vector))
    failures = []
    for case, call, argument in cases:
        env = vector if case.startswith(("vector", "PumaReachVector")) else single
        before = _state(env)
        if (why := _refused(call, argument)) is not None:
            failures.append(f"{case}: {why}")
        elif not _unchanged(before, env):
            failures.append(f"{case}: the env changed")
    assert len(cases) >= 300
    assert not failures, "\n".join(failures[:20]) + f"\n({len(failures)} of {len(cases)})"


def test_good_variants_are_taken(single: PumaReachEnv, vector: PumaReachVectorEnv) -> None:
    k = single.core.action_size
    for action in good_arrays((k,)):
        single.step(action)
    for actions in good_arrays((N, k)):
        vector.step(actions)
    single.reset(seed=np.int64(3), options={})
    vector.reset(seed=[1, None], options={"reset_mask": [True, False]})
    vector.reset(seed=np.int32(2))
    goal = single.core.goal[0]
    info = {"control_cost": 1.0}
    reward = single.compute_reward(goal.tolist(), goal.astype(np.float32), info)
    assert reward == pytest.approx(-0.1)  # at the goal (0), less 0.1 * the control cost
    rows = np.array([info, info], dtype=object)  # as hindsight replay buffers pass them
    assert vector.compute_reward(np.zeros((2, 3)), np.zeros((2, 3), int), rows).shape == (2,)
    columns = {"control_cost": np.zeros(N)}  # the vector env's own info
    assert vector.compute_reward(np.zeros((N, 3)), np.zeros((N, 3)), columns).tolist() == [0, 0]


@pytest.mark.parametrize(
    ("kwargs", "argument"),
    [
        ({"num_envs": 0}, "num_envs"), ({"num_envs": 1.5}, "num_envs"),
        ({"num_envs": True}, "num_envs"), ({"max_episode_steps": 0}, "max_episode_steps"),
        ({"max_episode_steps": "x"}, "max_episode_steps"),
        ({"autoreset_mode": "sometimes"}, "autoreset_mode"),
    ],
)  # fmt: skip
def test_the_vector_envs_own_arguments_are_checked(kwargs: dict[str, Any], argument: str) -> None:
    args = {"num_envs": N, **kwargs}
    assert _refused(lambda: PumaReachVectorEnv(**args), argument) is None


def test_step_before_reset_is_one_line_too() -> None:
    env = PumaReachVectorEnv(N)
    with pytest.raises(ValueError, match=r"^ikservo/PumaReach-v0: step: called before reset\(\)"):
        env.step(np.zeros((N, env.core.action_size)))


def test_through_gymnasium_make_the_refusal_is_the_same(single: PumaReachEnv) -> None:
    env = gym.make(ENV_ID)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"^ikservo/PumaReach-v0: action: got str of shape"):
        env.step("abc")
    with pytest.raises(ValueError, match=r"^ikservo/PumaReach-v0: desired_goal: got shape"):
        env.unwrapped.compute_reward(np.zeros((5, 3)), np.zeros((4, 3)), {})  # type: ignore[attr-defined]
    with pytest.raises(ValueError, match=r"^ikservo/PumaReach-v0: options: got the key 'x'"):
        env.reset(options={"x": 1})
    vec = gym.make_vec(ENV_ID, num_envs=2)
    vec.reset(seed=0)
    with pytest.raises(ValueError, match=r"^ikservo/PumaReach-v0: actions: got ndarray of shape"):
        vec.step(np.zeros(3))
