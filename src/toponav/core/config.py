"""Configuration helpers shared by the components' frozen config dataclasses."""

from __future__ import annotations

from typing import Any

from toponav.core.errors import ConfigError

MAX_TRIALS = 10_000
"""Default bound on the trials of one run (a typo'd ``--trials`` should not fill the memory);
``toponav run --max-trials N`` lifts it."""


def nested_config(owner: Any, name: str, cls: type) -> None:
    """In a frozen dataclass's ``__post_init__``: make field ``name`` a ``cls`` instance.

    A mapping (from a scenario's ``params``) becomes ``cls(**mapping)``; an unknown key or
    anything else than a mapping or a ``cls`` raises :class:`ConfigError` naming the field.
    """
    v = getattr(owner, name)
    if isinstance(v, dict):
        try:
            object.__setattr__(owner, name, cls(**v))
        except TypeError as err:
            raise ConfigError(f"{name}: {err}") from None
    elif not isinstance(v, cls):
        raise ConfigError(f"{name} must be a mapping of {cls.__name__} settings, got {v!r}")
