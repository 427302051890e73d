"""Gains files: the model they were made for, the servo they set, read and written from one schema.

A gains file is what ``ikservo gains design`` and ``ikservo tune`` write, and what ``ikservo run
--gains FILE``, ``run_scenario(gains=FILE)`` and ``ikservo gains step --gains FILE`` read::

    [model]
    name = "puma560"           # the model the gains were made for (a shipped name, or an MJCF stem)
    [servo]                    # optional: any key of a scenario's [servo] but design
    anti_windup = "clamp"
    [servo.gains]              # required: kp, ki, kd, one number or one per joint
    kp = [...]
    ki = [...]
    kd = [...]

:class:`GainsFile` declares it, reusing the scenario's declarations of ``[servo]``
(:class:`~ikservo.sim.scenario.tables.ServoSpec`): a key means the same in both. Any other table
or key, and any invalid value, is refused (``file: key: what is allowed``), and so is a file made
for another model (:meth:`GainsFile.check_model`). A file that names no model (as files written
before 2026-12-25 do) is refused with the line to add: a PUMA's and a Stanford arm's gains have
the same length (6), so nothing else would tell them apart.
"""

from __future__ import annotations

import dataclasses
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ikservo.models.errors import checked_path, shown_path
from ikservo.sim.scenario.edits import read_toml
from ikservo.sim.scenario.schema import (
    FieldError,
    Record,
    ScenarioError,
    declared,
    error_at,
    key,
    read_record,
)
from ikservo.sim.scenario.tables import ServoSpec
from ikservo.sim.scenario.toml_writer import dump_toml

if TYPE_CHECKING:
    from ikservo.controllers.gains import PIDGains

__all__ = ["GainsFile", "gains_file_text", "gains_table", "model_id", "read_gains_file"]


def model_id(name: str) -> str:
    """The model a name denotes, as gains files record it: a shipped name, or an MJCF file's stem.

    ``puma560`` → ``puma560``; ``arms/my_arm.xml`` → ``my_arm`` (as
    :class:`~ikservo.models.loader.LoadedModel` names it).
    """
    return Path(name).stem if name.endswith(".xml") else name


def _check_model_name(value: str) -> str | None:
    return "must not be empty" if not value.strip() else None


ADD_MODEL = (
    "missing: a gains file names the model it was made for; if it was made for the PUMA, add "
    'the two lines [model] and name = "puma560" at its top (for another arm, its model\'s '
    "name), or write it again with `ikservo gains design MODEL`"
)

NO_DESIGN = (
    "not in a gains file: it holds [servo.gains] (kp, ki, kd); a design request goes in a "
    "scenario (or `ikservo gains design` writes the gains)"
)


@dataclass(frozen=True)
class GainsFile(Record):
    """A gains file's contents, checked (see the module docstring).

    Attributes:
        model: the model the gains were made for (:func:`model_id`).
        servo: the ``[servo]`` table; ``servo.gains`` holds kp, ki, kd.
        present: the ``[servo]`` keys the file sets (dotted paths within ``servo``), the ones a
            run takes from it; the others keep the scenario's values.
    """

    model: str | None = key(None, path="model.name", max_chars=255, check=_check_model_name)
    servo: ServoSpec = key(ServoSpec)
    present: tuple[str, ...] = dataclasses.field(default=(), compare=False)

    def check(self) -> None:
        """The file names its model and sets gains."""
        if self.model is None:
            raise FieldError("model.name", ADD_MODEL)
        if self.servo.gains is None:
            raise FieldError(
                "servo.gains", "missing; a gains file holds a [servo.gains] table with kp, ki, kd "
                "(as `ikservo gains design` writes)",
            )  # fmt: skip

    def edits(self) -> dict[str, Any]:
        """What a run takes from the file: each key it sets (``servo.anti_windup``) → its value."""
        by_path = {d.path: d for d in declared(ServoSpec)}
        return {f"servo.{p}": getattr(self.servo, by_path[p].field.name) for p in self.present}

    def check_model(self, source: str, model: str, whose: str) -> None:
        """Refuse gains made for another model than ``model`` (a name or an MJCF path).

        Args:
            source: the gains file, as messages show it.
            model: the model the gains are for (the scenario's ``model.name``, say).
            whose: where that model comes from, for the message (``"the scenario's
                model.name"``).

        Raises:
            ScenarioError: ``source: model.name: made for X, not Y; ...``.
        """
        wanted = model_id(model)
        if self.model != wanted:
            raise error_at(
                source, "model.name", f"{self.model!r}: these gains were made for {self.model}, "
                f"not for {wanted} ({whose}); allowed: gains made for {wanted} (`ikservo gains "
                f"design {model}` writes them)",
            )  # fmt: skip


def read_gains_file(path: str | Path) -> GainsFile:
    """Read and check a gains file (every table, key and value; the model named).

    Raises:
        ConfigError: ``file: key: what is allowed`` for an unreadable file, an unknown table or
            key, a bad value, no model named, or no gains.
    """
    source = shown_path(path)
    data = read_toml(checked_path(path))
    for name in ("kp", "ki", "kd"):
        if name in data:
            raise error_at(
                source, name, "gains go in a [servo.gains] table (and the model in [model])"
            )
    servo = data.get("servo")
    present = _present_keys(servo) if isinstance(servo, dict) else ()
    if "design" in present:
        raise error_at(source, "servo.design", NO_DESIGN)
    try:
        return read_record(GainsFile, data, present=present)
    except FieldError as exc:
        raise error_at(source, exc.key, exc.message) from None


def _present_keys(servo: dict[str, Any]) -> tuple[str, ...]:
    """The declared ``[servo]`` paths the table sets (``gains``, ``feedforward.bias``)."""
    out = []
    for d in declared(ServoSpec):
        node: Any = servo
        for part in d.path.split("."):
            node = node.get(part, dataclasses.MISSING) if isinstance(node, dict) else None
        if node is not dataclasses.MISSING and node is not None:
            out.append(d.path)
    return tuple(out)


def gains_table(gains: PIDGains) -> dict[str, list[float]]:
    """``[servo.gains]`` of a PIDGains: kp, ki, kd as lists, one number per joint."""
    return {"kp": gains.kp.tolist(), "ki": gains.ki.tolist(), "kd": gains.kd.tolist()}


def gains_file_text(model: str, servo: dict[str, Any], header: str = "") -> str:
    """A gains file's text: ``header`` lines (comments), ``[model] name``, the ``[servo]`` table.

    Args:
        model: the model the gains were made for: a name or an MJCF path (:func:`model_id`).
        servo: the ``[servo]`` keys to write; ``gains`` holds kp, ki, kd [N·m/rad,
            N·m/(rad·s), N·m·s/rad] (a slide's in N/m, N/(m·s), N·s/m).
        header: comment lines, each starting with ``#``.

    Raises:
        ScenarioError: the text would not read back as a gains file (a bug, not bad input).
    """
    options = {k: v for k, v in servo.items() if k != "gains"}
    text = (header.rstrip("\n") + "\n" if header else "") + "".join(
        dump_toml(tables).lstrip("\n") + "\n"
        for tables in ({"model": {"name": model_id(model)}}, {"servo": options})
        if any(tables.values())
    )
    text += "[servo.gains]\n" + dump_toml(servo.get("gains", {}))
    try:
        read_record(GainsFile, tomllib.loads(text))
    except (FieldError, ValueError) as exc:
        raise ScenarioError(f"a gains file for {model!r} does not read back: {exc}") from None
    return text
