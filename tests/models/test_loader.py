"""Loading, composing and packaging the models."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from ikservo.ik.chain import Chain
from ikservo.ik.kinematics import fk
from ikservo.models.errors import ConfigError, IkservoError, UnknownNameError
from ikservo.models.loader import available, keyframe_qpos, load
from tests import REPO


def test_available_lists_shipped_models() -> None:
    assert set(available()) >= {"puma560", "planar_2r"}


def test_unknown_model_lists_names_and_suggests() -> None:
    with pytest.raises(UnknownNameError) as err:
        load("puma56")
    message = str(err.value)
    assert "puma560" in message
    assert "planar_2r" in message
    assert "did you mean 'puma560'" in message
    assert isinstance(err.value, IkservoError)
    assert isinstance(err.value, KeyError)


def test_load_by_path() -> None:
    loaded = load(str(REPO / "models" / "planar_2r.xml"))
    assert loaded.name == "planar_2r"
    assert loaded.model.nq == 2


def test_tool_moves_ee_site_along_flange_z() -> None:
    plain, tooled = load("puma560").model, load("puma560", tool_length=0.1).model
    q = keyframe_qpos(plain)
    T_plain = fk(Chain.from_model(plain), q)
    T_tool = fk(Chain.from_model(tooled), q)
    np.testing.assert_allclose(T_tool[:3, 3], T_plain[:3, 3] + 0.1 * T_plain[:3, 2], atol=1e-12)
    np.testing.assert_allclose(T_tool[:3, :3], T_plain[:3, :3], atol=1e-12)
    assert mujoco.mj_name2id(tooled, mujoco.mjtObj.mjOBJ_SITE, "flange") >= 0


def test_payload_and_tool_mass_add_up() -> None:
    plain = load("puma560").model
    loaded = load("puma560", payload_kg=2.5, tool_length=0.2, tool_mass_kg=0.3)
    assert loaded.model.body_mass.sum() == pytest.approx(plain.body_mass.sum() + 2.8)
    payload = mujoco.mj_name2id(loaded.model, mujoco.mjtObj.mjOBJ_BODY, "payload")
    assert loaded.model.body_mass[payload] == pytest.approx(2.5)
    assert loaded.spec.body("payload") is not None


def test_targets_are_mocap_bodies_and_add_no_dofs() -> None:
    model = load("puma560", targets=3).model
    assert model.nmocap == 3
    assert model.nq == 6
    assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "target2") >= 0


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [({"payload_kg": -1.0}, "payload_kg"), ({"tool_length": float("nan")}, "tool_length")],
)
def test_bad_composition_is_a_config_error(kwargs: dict[str, float], field: str) -> None:
    with pytest.raises(ConfigError, match=field):
        load("puma560", **kwargs)  # type: ignore[arg-type]


def test_missing_keyframe_lists_available(puma: mujoco.MjModel) -> None:
    with pytest.raises(UnknownNameError, match="home"):
        keyframe_qpos(puma, "nope")


def test_wheel_install_is_one_package_that_finds_its_data_and_registers_the_env(
    tmp_path: Path,
) -> None:
    """A non-editable install holds ``ikservo`` alone at the top, finds the MJCF files as package
    data from elsewhere, beside a user's own ``models/`` and ``sim/``, and registers the gym env
    the gymnasium way (the ``ikservo:`` prefix imports it; no hook runs at interpreter start)."""
    target = tmp_path / "site"
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation",
         "--target", str(target), str(REPO)],
        check=True, cwd=tmp_path, capture_output=True,
    )  # fmt: skip
    tops = {p.name for p in target.iterdir() if not p.name.endswith(".dist-info")}
    assert tops - {"bin", "__pycache__"} == {"ikservo"}, tops
    assert not list(target.glob("*.pth"))
    loader = target / "ikservo" / "models" / "loader.py"
    assert loader.is_file() and not loader.is_symlink()
    user = tmp_path / "user"
    for own in ("models", "sim", "ik"):  # a user's own packages, as ML projects have
        (user / own).mkdir(parents=True)
        (user / own / "__init__.py").write_text("NOT_IKSERVO = True\n")
    code = (
        "import gymnasium as g, models; assert models.NOT_IKSERVO\n"
        "env = g.make('ikservo:ikservo/PumaReach-v0')\n"
        "import ikservo.models as m, ikservo.ik.chain as c\n"
        "print(m.__file__); print(len(c.Chain.from_model(m.load('puma560').model).joint_names))\n"
        "print(g.spec('ikservo/PumaReach-v0').vector_entry_point)"
    )
    env = {**os.environ, "PYTHONPATH": str(target), "PYTHONDEVMODE": "1"}
    done = subprocess.run(
        [sys.executable, "-c", code], check=True, cwd=user, env=env, capture_output=True,
        text=True,
    )  # fmt: skip
    out = done.stdout.split()
    assert out[0].startswith(str(target))
    assert out[1] == "6"
    assert out[2] == "ikservo.sim.env.vector:PumaReachVectorEnv"
    assert "ResourceWarning" not in done.stderr


@pytest.mark.parametrize("folder", ["sim", "ik", "controllers", "models"])
def test_a_folder_is_never_imported_under_its_bare_name(folder: str) -> None:
    """From the repository's root ``sim`` (say) is importable as a folder: it refuses, in one
    line, so that no module loads twice under two names."""
    done = subprocess.run(
        [sys.executable, "-c", f"import {folder}"], cwd=REPO, capture_output=True, text=True,
        check=False,
    )  # fmt: skip
    assert done.returncode == 1
    last = done.stderr.strip().splitlines()[-1]
    assert last == (
        f"ImportError: this folder is the package ikservo.{folder}: import ikservo.{folder}, "
        f"not {folder} (install ikservo, or put the folder that holds ikservo/ on sys.path)"
    )


ARM = """<mujoco>
  <worldbody><body name="l1"><joint name="j1"/><geom type="capsule" fromto="0 0 0 0 0 .5"
    size=".05"/><site name="ee" pos="0 0 .5"/></body></worldbody>
  <actuator><motor joint="j1" ctrlrange="-1 1" ctrllimited="true"/></actuator>
</mujoco>"""


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("not xml", r"bad\.xml: not XML \(line 1, column 1\)"),
        ("<robot/>", r"bad\.xml: not an MJCF model \(root element <robot>, expected <mujoco>\)"),
        ("<mujoco><include file='/etc/hostname'/></mujoco>", "names /etc/hostname, outside"),
        ("<mujoco><include file='../x.xml'/></mujoco>", r"names .*\.\./x\.xml, outside"),
        ("<mujoco><asset><mesh file='/etc/passwd'/></asset></mujoco>", "/etc/passwd, outside"),
        ("<mujoco><compiler meshdir='/'/></mujoco>", "outside the model's folder"),
        ("<!DOCTYPE m [<!ENTITY e SYSTEM 'file:///etc/passwd'>]><mujoco/>", "no DTD or entities"),
        ("<mujoco><worldbody><geom size='-1'/></worldbody></mujoco>", "no site 'ee'"),
        (ARM.replace('joint="j1" ctrl', 'joint="j9" ctrl'), "MuJoCo cannot compile it: Error:"),
        ("\xff\xfe", "not XML"),
    ],
)
def test_a_model_file_that_is_not_a_safe_mjcf_model_is_one_config_error(
    tmp_path: Path, text: str, message: str
) -> None:
    path = tmp_path / "m" / "bad.xml"
    path.parent.mkdir()
    path.write_text(text, encoding="latin-1")
    with pytest.raises(ConfigError, match=message) as err:
        load(str(path))
    assert "\n" not in str(err.value)


def test_an_include_inside_the_models_folder_is_fine(tmp_path: Path) -> None:
    (tmp_path / "parts").mkdir()
    (tmp_path / "parts" / "arm.xml").write_text(ARM)
    (tmp_path / "main.xml").write_text("<mujoco><include file='parts/arm.xml'/></mujoco>")
    assert load(str(tmp_path / "main.xml")).model.nq == 1


@pytest.mark.parametrize(
    ("name", "message"),
    [("nofile.xml", "no such file"), ("a\0b.xml", "NUL"), ("x" * 300 + ".xml", "too long")],
)
def test_a_model_path_that_cannot_be_read_is_one_config_error(name: str, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        load(name)


@pytest.mark.parametrize("name", available())
def test_a_loaded_model_pickles_with_its_specification(name: str) -> None:
    import pickle

    loaded = load(name, tool_length=0.05, payload_kg=0.5) if name == "puma560" else load(name)
    again = pickle.loads(pickle.dumps(loaded))
    assert again.name == loaded.name
    for field in ("body_mass", "body_pos", "jnt_range", "actuator_ctrlrange", "geom_size"):
        assert np.array_equal(getattr(again.model, field), getattr(loaded.model, field)), field
    recompiled = again.spec.compile()  # the specification's text: MuJoCo writes 6 digits
    assert recompiled.nbody == loaded.model.nbody and recompiled.njnt == loaded.model.njnt
    np.testing.assert_allclose(recompiled.body_mass, loaded.model.body_mass, rtol=1e-5)
