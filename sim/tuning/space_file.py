"""Reading a tuning study's search-space file (TOML; the format is in :mod:`sim.tuning.space`).

:func:`load_space` checks every entry and resolves every bound to a number, the raw gains'
defaults through the pole placement on the study's plants.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from ikservo.controllers.observer import MAX_GAIN_DT
from ikservo.controllers.pid import AntiWindup
from ikservo.controllers.placement import JointPlant, place_gains
from ikservo.models.errors import ConfigError, IkservoError, UnknownNameError, shown_path
from ikservo.sim.scenario.schema import default_of
from ikservo.sim.scenario.tables import DesignSpec
from ikservo.sim.tuning.space import COORDINATES, DEFAULTS, GAIN_KEYS, LOG_SCALE, Group, SearchSpace

# ζ of the pole placement that gives the raw bounds' defaults: the default design's
_RAW_DAMPING: float = default_of(DesignSpec, "damping")
_TOP_KEYS = {
    "coordinates",
    "groups",
    "filter_tau_s",
    "observer_hz",
    "anti_windup",
    "grid_points",
    "kp",
    "ki",
    "kd",
    "bandwidth_hz",
    "damping",
}


def load_space(path: str | Path | None, plants: list[JointPlant]) -> SearchSpace:
    """Read a space file (None: the defaults) for the joints of ``plants``.

    Raises:
        ConfigError: ``file: key: what is allowed`` for an unreadable file or a bad entry.
    """
    from ikservo.sim.scenario.edits import read_toml

    where = "search space (defaults)" if path is None else f"--space {shown_path(path)}"
    try:
        table: dict[str, Any] = {} if path is None else read_toml(Path(path))
    except IkservoError as exc:  # "FILE: not valid TOML …": the option too
        raise ConfigError(f"--space {exc}") from None
    return _resolve(table, plants, where)


def _resolve(table: dict[str, Any], plants: list[JointPlant], where: str) -> SearchSpace:
    unknown = sorted(set(table) - _TOP_KEYS)
    if unknown:
        raise ConfigError(
            f"{where}: unknown key(s) {unknown}; allowed: {', '.join(sorted(_TOP_KEYS))}"
        )
    coordinates = table.get("coordinates", DEFAULTS["coordinates"])
    if coordinates not in COORDINATES:
        raise ConfigError(
            f"{where}: coordinates: {coordinates!r}; allowed: {', '.join(COORDINATES)}"
        )
    other = GAIN_KEYS["raw" if coordinates == "placement" else "placement"]
    for key in other:
        if key in table:
            raise ConfigError(
                f"{where}: {key}: not a {coordinates} coordinate; allowed: "
                f"{', '.join(GAIN_KEYS[coordinates])}"
            )
    names = [p.joint for p in plants]
    dt = plants[0].dt
    shared = {k: _bounds(table, k, where, dt) for k in GAIN_KEYS[coordinates] if k in table}
    groups = []
    seen: set[str] = set()
    for name, spec in _group_tables(table, names, where).items():
        joints = spec.get("joints")
        if not (isinstance(joints, list) and joints and all(isinstance(j, str) for j in joints)):
            raise ConfigError(f"{where}: groups.{name}.joints: a list of joint names")
        for j in joints:
            if j not in names:
                raise ConfigError(
                    f"{where}: groups.{name}.joints: {UnknownNameError('joint', j, names)}"
                )
            if j in seen:
                raise ConfigError(f"{where}: groups.{name}.joints: {j!r} is in two groups")
            seen.add(j)
        extra = sorted(set(spec) - {"joints", *GAIN_KEYS[coordinates]})
        if extra:
            raise ConfigError(
                f"{where}: groups.{name}: unknown key(s) {extra}; allowed: joints, "
                f"{', '.join(GAIN_KEYS[coordinates])}"
            )
        own = {
            k: _bounds(spec, k, f"{where}: groups.{name}", dt)
            for k in GAIN_KEYS[coordinates]
            if k in spec
        }
        members = [plants[names.index(j)] for j in joints]
        bounds = {
            k: own.get(k) or shared.get(k) or _default(k, coordinates, members, dt)
            for k in GAIN_KEYS[coordinates]
        }
        groups.append(Group(name, tuple(joints), bounds))
    missing = [j for j in names if j not in seen]
    if missing:
        raise ConfigError(
            f"{where}: groups: joints {missing} are in no group; every joint needs one"
        )
    aw = table.get("anti_windup", DEFAULTS["anti_windup"])
    aw = [aw] if isinstance(aw, str) else aw
    allowed = [m.value for m in AntiWindup]
    if not (isinstance(aw, list) and aw and all(a in allowed for a in aw)):
        raise ConfigError(f"{where}: anti_windup: {aw!r}; allowed: a list of {', '.join(allowed)}")
    points = table.get("grid_points", DEFAULTS["grid_points"])
    if isinstance(points, bool) or not isinstance(points, int) or not 2 <= points <= 100:
        raise ConfigError(f"{where}: grid_points: {points!r}; allowed: an integer 2-100")
    return SearchSpace(
        coordinates,
        tuple(groups),
        _bounds(table, "filter_tau_s", where, dt, DEFAULTS),
        tuple(dict.fromkeys(aw)),
        points,
        tuple(plants),
        _bounds(table, "observer_hz", where, dt) if "observer_hz" in table else None,
    )


def _group_tables(table: dict[str, Any], names: list[str], where: str) -> dict[str, Any]:
    groups = table.get("groups")
    if groups is None:
        return {j: {"joints": [j]} for j in names}
    if not (
        isinstance(groups, dict) and groups and all(isinstance(v, dict) for v in groups.values())
    ):
        raise ConfigError(f"{where}: groups: tables [groups.NAME] with joints = [...]")
    for name in groups:
        if not name.replace("_", "").isalnum() or name in _TOP_KEYS:
            raise ConfigError(f"{where}: groups.{name}: a name of letters, digits and _")
    return dict(groups)


def _bounds(
    table: dict[str, Any], key: str, where: str, dt: float, defaults: dict[str, Any] | None = None
) -> tuple[float, float]:
    """(low, high) of ``key``: a [low, high] pair or one number (fixed), checked."""
    value = table.get(key, (defaults or {}).get(key))
    pair = (
        [value, value] if isinstance(value, int | float) and not isinstance(value, bool) else value
    )
    unit = {"bandwidth_hz": " [Hz]", "observer_hz": " [Hz]", "filter_tau_s": " [s]"}.get(key, "")
    if not (
        isinstance(pair, list)
        and len(pair) == 2
        and all(isinstance(v, int | float) and not isinstance(v, bool) for v in pair)
    ):
        raise ConfigError(f"{where}: {key}: {value!r}; allowed: [low, high]{unit} or one number")
    low, high = float(pair[0]), float(pair[1])
    positive = key in LOG_SCALE or key == "damping"
    if not (
        math.isfinite(low)
        and math.isfinite(high)
        and low <= high
        and (low > 0 if positive else low >= 0)
    ):
        bound = "0 < low" if positive else "0 <= low"
        raise ConfigError(f"{where}: {key}: [{low:g}, {high:g}]; allowed: finite, {bound} <= high")
    top = MAX_GAIN_DT / (2 * math.pi * dt)
    if key == "observer_hz" and high > top:
        raise ConfigError(
            f"{where}: {key}: {high:g} Hz is too fast for the observer at the {dt:g} s servo "
            f"period; allowed: at most {top:.3g} Hz (2π·bandwidth·dt <= {MAX_GAIN_DT})"
        )
    if key == "bandwidth_hz" and high > 0.05 / dt:
        raise ConfigError(
            f"{where}: {key}: {high:g} Hz is past a tenth of Nyquist for the "
            f"{dt:g} s servo period; allowed: at most {0.05 / dt:g} Hz"
        )
    return low, high


def _default(
    key: str, coordinates: str, plants: list[JointPlant], dt: float
) -> tuple[float, float]:
    """A key's default bounds: the shared default, or for raw gains the placement's range."""
    if coordinates == "placement":
        return _bounds(DEFAULTS, key, "defaults", dt)
    low_hz, high_hz = DEFAULTS["bandwidth_hz"]
    index = GAIN_KEYS["raw"].index(key)
    lows = [place_gains(p, low_hz, _RAW_DAMPING)[index] for p in plants]
    highs = [place_gains(p, high_hz, _RAW_DAMPING)[index] for p in plants]
    low = max(min(lows), 1e-6)  # kd may be 0 where the joint's damping exceeds it
    return low, max(max(highs), low)
