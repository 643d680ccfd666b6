"""The scikit-learn-style plumbing shared by the RSS ranging models (:class:`~pocketnav.rss.
PathLossModel`, :class:`~pocketnav.rss.GmmRanging`): the parameters are the dataclass fields
(``get_params`` / ``set_params``), and a fitted model goes to a dict and back (``to_dict`` /
``from_dict``), a malformed dict raising an :class:`~pocketnav.errors.InputError`."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, fields
from typing import Any, ClassVar, Self

from pocketnav.errors import ConfigError, InputError, NotFittedError


@dataclass(eq=False, repr=False)
class FittedModel(ABC):
    """Base of the ranging models; a subclass is a dataclass of its parameters and defines
    ``is_fitted``, ``_check_params``, ``_fitted_dict`` and ``_restore_fitted``."""

    WHAT: ClassVar[str] = "model"
    """How a malformed model dict is named in the InputError (``"path-loss model"``)."""

    def get_params(self, deep: bool = True) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in fields(self)}

    def set_params(self, **params: Any) -> Self:
        known = self.get_params()
        for k, v in params.items():
            if k not in known:
                raise ConfigError(f"{type(self).__name__}: unknown parameter {k!r}")
            setattr(self, k, v)
        return self

    @property
    @abstractmethod
    def is_fitted(self) -> bool:
        """Whether the model holds fitted values."""

    def _check_fitted(self) -> None:
        if not self.is_fitted:
            raise NotFittedError(f"{type(self).__name__} is not fitted yet: call fit(rss_dbm, d_m) "
                                 "first")

    @abstractmethod
    def _check_params(self) -> None:
        """Raise a ConfigError for an invalid parameter."""

    @abstractmethod
    def _fitted_dict(self) -> dict[str, Any]:
        """The fitted values, JSON-ready (the part of :meth:`to_dict` beside ``params``)."""

    @abstractmethod
    def _restore_fitted(self, d: dict[str, Any]) -> None:
        """Set the fitted values from :meth:`to_dict` output."""

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready parameters (``params``) and fitted values; :meth:`from_dict` restores the
        model exactly."""
        self._check_fitted()
        return {"params": self.get_params(), **self._fitted_dict()}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Self:
        """Restore a fitted model from :meth:`to_dict` output, exactly (InputError naming a
        missing key or a bad value)."""
        try:
            m = cls(**d["params"])
            m._check_params()
            m._restore_fitted(d)
        except InputError:
            raise
        except KeyError as exc:
            raise InputError(f"{cls.WHAT}: missing key {exc}") from None
        except (TypeError, ValueError) as exc:  # a ConfigError is a ValueError
            raise InputError(f"{cls.WHAT}: bad value ({exc})") from None
        return m
