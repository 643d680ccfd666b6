"""The checked dict round trip of pocketnav's frozen configuration dataclasses (:class:`ConfigDict`),
shared by the IMU pipeline's (:mod:`pocketnav.imu.config`, :mod:`pocketnav.imu.attitude`) and the
filters' configurations (:mod:`pocketnav.fusion.config`)."""

from __future__ import annotations

import math
from collections.abc import Callable, Collection, Mapping
from dataclasses import asdict, fields
from numbers import Integral, Real
from typing import Any, ClassVar, Self

from pocketnav.errors import ConfigError

RULES: dict[str, tuple[Callable[[Any], bool], str]] = {
    "any": (lambda v: True, "a finite number"),
    "positive": (lambda v: v > 0, "a finite positive number"),
    "non-negative": (lambda v: v >= 0, "a finite non-negative number"),
    "correlation": (lambda v: -1 <= v <= 1, "a number in [-1, 1]"),
    "share": (lambda v: 0 < v <= 1, "a number in (0, 1]"),
    "probability": (lambda v: 0 <= v <= 1, "a number in [0, 1]"),
    "count": (lambda v: isinstance(v, Integral) and int(v) >= 0, "an integer >= 0"),
    "positive count": (lambda v: isinstance(v, Integral) and int(v) >= 1, "a positive integer"),
}
"""The rules of :meth:`ConfigDict.check_numbers`: name -> (test of a finite real number, what the
error message says was expected)."""


def is_real(v: Any) -> bool:
    """Whether ``v`` is a real number: an ``int``, a ``float`` or numpy's, not a ``bool`` (JSON's
    ``true``) nor a string (JSON's ``"0.5"``)."""
    return isinstance(v, Real) and not isinstance(v, bool)


def check_number(where: str, v: Any, rule: str = "any") -> None:
    """A finite real number (:func:`is_real`) meeting ``rule`` (one of :data:`RULES`), else a
    :class:`ConfigError` naming ``where`` (``Class.field``), what was expected and the value."""
    test, what = RULES[rule]
    if not (is_real(v) and math.isfinite(v) and test(v)):
        raise ConfigError(f"{where}: expected {what}, got {v!r}")


class ConfigDict:
    """Dict round trip of a frozen configuration dataclass: ``to_dict``, ``from_dict`` (unknown
    keys refused with a :class:`ConfigError` naming them) and ``replace``. Shared by the filters' and
    the IMU pipeline's configurations."""

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)  # type: ignore[call-overload]

    LEGACY_KEYS: ClassVar[dict[str, str]] = {}
    """Keys of older model files and their current names (read by :meth:`from_dict`)."""

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Self:
        d = {cls.LEGACY_KEYS.get(k, k): v for k, v in d.items()}
        known = {f.name for f in fields(cls)}  # type: ignore[arg-type]
        unknown = set(d) - known
        if unknown:
            raise ConfigError(f"{cls.__name__}: unknown key(s) {sorted(unknown)}; expected "
                              f"{sorted(known)}")
        return cls(**d)

    def check_numbers(self, default: str, rules: Mapping[str, str] | None = None,
                      skip: Collection[str] = ()) -> None:
        """The numeric fields' one check (each configuration's ``__post_init__``): every field
        but ``skip`` (its own check) passes :func:`check_number` with its rule,
        ``rules.get(name, default)``."""
        rules = rules or {}
        for f in fields(self):  # type: ignore[arg-type]
            if f.name not in skip:
                check_number(f"{type(self).__name__}.{f.name}", getattr(self, f.name),
                             rules.get(f.name, default))

    def replace(self, **kw: Any) -> Self:
        d = self.to_dict()
        d.update(kw)
        return type(self).from_dict(d)
