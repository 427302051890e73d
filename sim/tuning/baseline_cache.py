"""The baselines of an arm, kept between studies: :func:`cached_baselines`.

A study stores its baselines with it; a new study (another ``--out``, ``--study`` or storage) of
the same arm and scenario would compute them again (the manual procedure's 114 step tests). They
are a pure function of what :func:`~.baselines.compute_baselines` reads, so they are also kept in
``$XDG_CACHE_HOME/ikservo/baselines/`` (by default ``~/.cache/ikservo``), one JSON file per key.

The key is a SHA-256 over every input of the computation: the controller's model (MuJoCo's
binary model file of ``plan.nominal``, so every option, body, joint and actuator limit), the
chain's joints and addresses, the start configuration ``plan.q0`` (its bytes), the servo's
derivative filter and anti-windup mode, the default design's bandwidth and damping, the joint
plants, the source of every module of the computation (so a changed procedure misses), and the
MuJoCo and numpy versions. The objective and the noise seeds are not in it: they do not enter
the baselines' gains or the manual procedure's trials (each run evaluates the baselines again
on its own objective and seeds). A file that cannot be read or does not hold the key it is
named after is ignored and written again; a folder that cannot be written is skipped.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import mujoco
import numpy as np

from ikservo.controllers import gains, pid, placement, step_test
from ikservo.controllers.placement import JointPlant
from ikservo.models.errors import ConfigError
from ikservo.sim.planning.plan import Plan
from ikservo.sim.runs import files
from ikservo.sim.scenario.scenario import DesignSpec
from ikservo.sim.tuning import baselines as baselines_module
from ikservo.sim.tuning.baselines import Baselines, compute_baselines

FOLDER = "baselines"
_CODE = (step_test, placement, pid, gains, baselines_module)  # and the servo kernel, below


def cache_folder() -> Path:
    """``$XDG_CACHE_HOME/ikservo/baselines``, by default ``~/.cache/ikservo/baselines``."""
    return files.cache_folder() / FOLDER


def baselines_key(plan: Plan, plants: list[JointPlant]) -> str:
    """The hex SHA-256 of every input of :func:`compute_baselines` (see the module docstring)."""
    h = hashlib.sha256()
    model = plan.nominal
    blob = np.zeros(mujoco.mj_sizeModel(model), dtype=np.uint8)
    mujoco.mj_saveModel(model, None, blob)
    h.update(blob.tobytes())
    chain = plan.chain
    design = DesignSpec()
    h.update(
        repr(
            (
                tuple(chain.joint_names),
                np.asarray(chain.qpos_adr).tolist(),
                np.asarray(chain.dof_adr).tolist(),
                float(plan.servo.filter_tau),
                plan.servo.anti_windup.value,
                design.bandwidth,
                design.damping,
                plants,
                mujoco.__version__,
                np.__version__,
            )
        ).encode()
    )
    h.update(np.asarray(plan.q0, dtype=np.float64).tobytes())
    kernel = Path(pid.__file__).with_name("_servo_kernel.py")
    for source in [*(Path(m.__file__ or "") for m in _CODE), kernel]:
        h.update(source.read_bytes())
    return h.hexdigest()


def cached_baselines(plan: Plan, plants: list[JointPlant]) -> tuple[Baselines, bool]:
    """The baselines of the plan's arm from the cache, or computed (and kept); and if cached.

    Args:
        plan: the first tuning scenario's plan.
        plants: its joint plants.
    """
    key = baselines_key(plan, plants)
    path = cache_folder() / f"{key}.json"
    try:
        stored = json.loads(path.read_text())
        if stored.get("key") == key:
            return Baselines.from_dict(stored["baselines"]), True
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        pass  # none yet, or unreadable: computed again below
    baselines = compute_baselines(plan, plants)
    body = json.dumps({"key": key, "baselines": baselines.as_dict()})
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        files.write_text_atomic(path, body)  # whole or not at all: two studies may write it
    except (OSError, ConfigError):
        pass  # a cache that cannot be written: the study still stores its own
    return baselines, False
