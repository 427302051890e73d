"""``reset(options={"goal": ..., "q": ...})``: honoured in the single and the vector env, refused
when wrong (generated cases, as in ``test_env_inputs.py``), and the env unchanged by a refusal."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from functools import partial
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import ikservo  # noqa: F401  (registers the ids)
from ikservo.ik.kinematics import fk
from ikservo.models.errors import ConfigError
from ikservo.sim.env import ENV_ID, POSE_ID
from ikservo.sim.env.pose import quaternions
from ikservo.sim.env.reach import PumaReachEnv
from ikservo.sim.env.vector import PumaReachVectorEnv
from tests.sim.env.test_env_inputs import bad_arrays
from tests.sim.env.test_env_vector import _same

N = 2
EDGE = [[0.7, -0.3, 0.4], [0.95, 0.0, 0.7]]  # reach ends at x ≈ 0.91 m: part of it is unreachable
UNREACHABLE = [0.94, -0.15, 0.55]  # inside EDGE, beyond the arm's reach


def _goal_in_region(env: Any, seed: int) -> np.ndarray:
    """A goal the env could have drawn itself (another seed's)."""
    probe = PumaReachEnv(**{"task": env.config.task, "model": env.config.model})
    probe.reset(seed=seed)
    goal: np.ndarray = probe.core.goal[0].copy()
    return goal


@pytest.mark.parametrize("env_id", [ENV_ID, POSE_ID])
def test_the_goal_option_is_the_episodes_goal_and_the_next_reset_draws_again(env_id: str) -> None:
    env = gym.make(env_id)
    goal = _goal_in_region(env.unwrapped, 123)
    obs, info = env.reset(seed=0, options={"goal": goal.tolist()})
    np.testing.assert_array_equal(obs["desired_goal"], goal)
    assert info["distance"] == pytest.approx(np.linalg.norm(obs["achieved_goal"][:3] - goal[:3]))
    drawn, _ = env.reset(seed=0)
    assert not np.array_equal(drawn["desired_goal"], goal)
    if env_id == POSE_ID:  # either sign of the quaternion: the env keeps w >= 0
        flipped = np.concatenate([goal[:3], -goal[3:]])
        obs, _ = env.reset(seed=0, options={"goal": flipped})
        np.testing.assert_allclose(obs["desired_goal"], goal, atol=1e-15)


def test_the_start_option_starts_the_episode_there_at_rest() -> None:
    env = PumaReachEnv(reset_noise_scale=0.05)
    q = env.core.q_home + np.array([0.1, -0.1, 0.05, 0.2, -0.1, 0.3])
    obs, _ = env.reset(seed=0, options={"q": q})
    layout = env.observation_layout
    np.testing.assert_array_equal(obs["observation"][layout["q"]], q)  # no reset noise
    np.testing.assert_array_equal(obs["observation"][layout["qd"]], np.zeros(6))
    np.testing.assert_allclose(obs["achieved_goal"], fk(env.core.chain, q)[:3, 3], atol=1e-12)
    assert env.core.goals.reachable(obs["desired_goal"][None], q)[0]
    for _ in range(3):  # the command starts at the start's tool point: no jump to the box
        obs, *_, info = env.step(np.zeros(3, np.float32))
        assert not info["action_clipped"] and info["tracking_error"] < 1e-3


def test_the_vector_env_takes_one_goal_for_all_or_one_per_sub_env() -> None:
    """(3,): every reset sub-env's, equal to gymnasium's SyncVectorEnv handing it to each env;
    (N, 3): one per sub-env; with a reset mask only the masked rows change."""
    kwargs: dict[str, Any] = {"sensor_noise": [1e-4, 1e-3], "max_episode_steps": 4}
    native = gym.make_vec(ENV_ID, num_envs=N, vectorization_mode="vector_entry_point", **kwargs)
    sync = gym.make_vec(ENV_ID, num_envs=N, vectorization_mode="sync", **kwargs)
    unwrapped = native.unwrapped
    goal, other = _goal_in_region(unwrapped, 1), _goal_in_region(unwrapped, 2)
    q = native.unwrapped.core.q_home + 0.05  # type: ignore[attr-defined]
    options = {"goal": goal, "q": q}
    _same(native.reset(seed=3, options=dict(options)), sync.reset(seed=3, options=dict(options)))
    native.action_space.seed(0)
    for k in range(6):  # through an autoreset, which draws its goals again
        actions = native.action_space.sample()
        _same(native.step(actions), sync.step(actions), f"step {k}")
    obs, _ = native.reset(seed=3, options={"goal": np.stack([goal, other])})
    np.testing.assert_array_equal(obs["desired_goal"], np.stack([goal, other]))
    mask = np.array([False, True])
    obs, _ = native.reset(options={"goal": np.stack([other, goal]), "reset_mask": mask})
    np.testing.assert_array_equal(obs["desired_goal"], np.stack([goal, goal]))


def _state(env: PumaReachEnv | PumaReachVectorEnv) -> list[Any]:
    c = env.core
    rngs = [env.np_random] if isinstance(env, PumaReachEnv) else env._rngs
    bits = [r.bit_generator.state for r in rngs if r is not None]
    return [c.q.copy(), c.qd.copy(), c.q_sp.copy(), c.T_cmd.copy(), c.goal.copy(), bits]


def _cases(envs: dict[str, Any]) -> Iterator[tuple[str, Callable[[], Any], str, Any]]:
    """(case, the call, the option it must name, the env) for both envs and both tasks."""
    for name in ("single", "vector", "pose", "edge"):
        env = envs[name]
        vector = isinstance(env, PumaReachVectorEnv)
        g, n = env.core.goal_size, env.core.chain.n

        def reset(options: dict[str, Any], env: Any = env) -> Callable[[], Any]:
            return partial(env.reset, options=options)

        for label, bad in bad_arrays((N, g) if vector else (g,)):
            if not (vector and label == "flat" and g == 3):  # (6,) is no goal, refused below
                yield f"{name} goal {label}", reset({"goal": bad}), "options['goal']", env
        for label, bad in bad_arrays((N, n) if vector else (n,)):
            yield f"{name} q {label}", reset({"q": bad}), "options['q']", env
        ch = env.core.chain
        for j in range(n):
            for side, value in (("below", ch.q_lower[j] - 1e-3), ("above", ch.q_upper[j] + 1e-3)):
                q = env.core.q_home.copy()
                q[j] = value
                yield f"{name} q{j + 1} {side} its limit", reset({"q": q}), "options['q']", env
        outside = [*(env.core.ee[0] + 1.0), *([1.0, 0.0, 0.0, 0.0] if g == 7 else [])]
        yield f"{name} goal outside the region", reset({"goal": outside}), "options['goal']", env
        good = _goal_in_region(env, 5)
        yield f"{name} good goal, bad q", reset({"goal": good, "q": "x"}), "options['q']", env
        yield f"{name} unknown option", reset({"goal": good, "start": 0}), "options", env
        if g == 7:
            for label, quat in (("norm 2", [2.0, 0, 0, 0]), ("zero", [0.0, 0, 0, 0])):
                bad = [*good[:3], *quat]
                yield f"{name} quaternion {label}", reset({"goal": bad}), "options['goal']", env
            R = np.diag([-1.0, -1.0, 1.0]) @ fk(env.core.chain, env.core.q_home)[:3, :3]
            turned = [*good[:3], *quaternions(R[None])[0]]  # half a turn about z
            yield (
                f"{name} orientation the arm cannot take there on its branch",
                reset({"goal": turned}), "options['goal']", env,
            )  # fmt: skip
    edge = envs["edge"]
    yield (
        "edge unreachable",
        partial(edge.reset, options={"goal": UNREACHABLE}),
        "options['goal']",
        edge,
    )


def test_every_bad_goal_or_start_is_one_line_naming_it_and_changes_nothing() -> None:
    envs: dict[str, Any] = {
        "single": PumaReachEnv(), "vector": PumaReachVectorEnv(N),
        "pose": PumaReachEnv(task="pose"), "edge": PumaReachEnv(goal_region=EDGE),
    }  # fmt: skip
    for env in envs.values():
        env.reset(seed=0)
    failures, count = [], 0
    for case, call, option, env in _cases(envs):
        count += 1
        before = _state(env)
        try:
            call()
            failures.append(f"{case}: accepted")
            continue
        except ConfigError as exc:
            line = str(exc)
            if not line.startswith(f"{ENV_ID}: {option}: got ") or "\n" in line:
                failures.append(f"{case}: {line}")
            elif "allowed: " not in line:
                failures.append(f"{case}: does not say what is allowed: {line}")
        except Exception as exc:  # the failure is what the test reports
            failures.append(f"{case}: {type(exc).__name__}: {exc}")
        after = _state(env)
        if not all(_equal(a, b) for a, b in zip(before, after, strict=True)):
            failures.append(f"{case}: the env changed")
    assert count >= 250
    assert not failures, "\n".join(failures[:20]) + f"\n({len(failures)} of {count})"


def _equal(a: Any, b: Any) -> bool:
    return np.array_equal(a, b) if isinstance(a, np.ndarray) else bool(a == b)


def test_the_refusal_reads_well() -> None:
    env = PumaReachEnv(goal_region=EDGE)
    with pytest.raises(ValueError, match=r"options\['goal'\]: got \[0.94, -0.15, 0.55\], which "
                       r"the IK does not reach from home on its branch; allowed: a point of the "
                       r"goal region \[\[0.7, -0.3, 0.4\], \[0.95, 0.0, 0.7\]\] m"):  # fmt: skip
        env.reset(options={"goal": UNREACHABLE})
    with pytest.raises(ValueError, match=r"options\['q'\]: got .* with joint 2 at -1 outside"):
        env.reset(options={"q": [0.0, -1.0, 0.0, 0.0, 0.0, 0.0]})
