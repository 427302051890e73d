"""The id in front of the reach env's refusals: the one the env was made as.

The checks (:mod:`ikservo.sim.env.inputs`, the configuration, the options) raise an
:class:`InputError`, its message without an id; each public method of the single and the vector
env is decorated with :func:`named`, which turns it into the ``ConfigError``
``"<env_id>: ..."`` at the env's boundary. ``env_id`` is the env's ``spec.id`` once
``gymnasium.make`` (or ``make_vec``) has set it; while it is being built, the ``env_id`` keyword
its registration passes (:func:`ikservo.sim.env.register`); built directly, the class's
``default_id``. Nothing is added to a call that succeeds but the wrapper's call.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any, TypeVar, cast

from ikservo.models.errors import ConfigError

F = TypeVar("F", bound=Callable[..., Any])


class InputError(ConfigError):
    """A refused input, its message still without the env's id (:func:`named` adds it)."""


def named(method: F) -> F:
    """Decorate an env's public method: an :class:`InputError` leaves it as ``"<env_id>: ..."``.

    The env has an ``env_id`` (property). The wrapper costs one call; an error already named (a
    plain ``ConfigError``) passes as it is, so a public method calling another is named once.
    """

    @functools.wraps(method)
    def checked(self: Any, *args: Any, **kwargs: Any) -> Any:
        try:
            return method(self, *args, **kwargs)
        except InputError as exc:
            raise ConfigError(f"{self.env_id}: {exc}") from None

    return cast(F, checked)


def env_id(value: Any, default: str) -> str:
    """The ``env_id`` an env is built with: a non-empty str (its registration passes it)."""
    if not isinstance(value, str) or not value:
        shown = repr(value)[:60]
        raise InputError(f"env_id: got {shown}; allowed: a registered id such as {default!r}")
    return value
