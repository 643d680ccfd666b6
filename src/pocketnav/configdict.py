"""The checked dict round trip of pocketnav's frozen configuration dataclasses (:class:`ConfigDict`),
shared by the IMU pipeline's (:mod:`pocketnav.imu.config`, :mod:`pocketnav.imu.attitude`) and the
filters' configurations (:mod:`pocketnav.fusion.config`)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, fields
from typing import Any, ClassVar, Self

from pocketnav.errors import ConfigError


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

    def replace(self, **kw: Any) -> Self:
        d = self.to_dict()
        d.update(kw)
        return type(self).from_dict(d)
