"""One convention for the parameters of a method: a frozen ``*Params`` dataclass.

A method's options are one frozen dataclass derived from :class:`Params`:

* every field has a default and a documented reason (``param(default, "why")``; the
  text is kept in the field's metadata and listed by :meth:`Params.table`);
* :meth:`Params.validate` checks the values and raises
  :class:`~pcrecon.errors.InvalidParameter` naming the field; it runs when an object
  is made (``__post_init__``), so an invalid parameter set cannot exist;
* :meth:`Params.from_dict` builds one from a mapping of overrides (unknown names raise,
  listing the known ones); :meth:`Params.to_dict` gives the values back in field order.

A method takes its ``params`` keyword-only after the data, as an instance (or, where a
dict was accepted before, anything :meth:`Params.coerce` takes).  Limits every command
shares (sizes, memory) are in :mod:`pcrecon.limits`, not here.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Mapping
from typing import Any, ClassVar, TypeVar

from pcrecon.errors import InvalidParameter

P = TypeVar("P", bound="Params")


def param(default: Any, doc: str) -> Any:
    """A field of a ``*Params`` dataclass: its default and why (units in the text)."""
    return dataclasses.field(default=default, metadata={"doc": doc})


@dataclasses.dataclass(frozen=True)
class Params:
    """Base of the frozen parameter tables of the methods (see the module docstring)."""

    #: the method's name in messages ("unknown <what> parameter(s) ...")
    what: ClassVar[str] = "method"

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Raise :class:`InvalidParameter` on an invalid value (subclasses extend it)."""

    def check(self: P) -> P:
        """Validate again and return ``self`` (for call chains)."""
        self.validate()
        return self

    @classmethod
    def names(cls) -> tuple:
        return tuple(f.name for f in dataclasses.fields(cls))

    @classmethod
    def from_dict(cls: type[P], overrides: Mapping | None = None) -> P:
        """Defaults with ``overrides`` applied; unknown names raise :class:`InvalidParameter`."""
        overrides = dict(overrides or {})
        unknown = set(overrides) - set(cls.names())
        if unknown:
            raise InvalidParameter(
                f"unknown {cls.what} parameter(s) {sorted(unknown)}; expected some of {sorted(cls.names())}")
        return cls(**overrides)

    @classmethod
    def coerce(cls: type[P], value: P | Mapping | None) -> P:
        """``value`` itself when it is an instance, else :meth:`from_dict` of it."""
        if isinstance(value, cls):
            return value
        if value is not None and not isinstance(value, Mapping):
            raise InvalidParameter(f"{cls.what} parameters must be a {cls.__name__} or a dict, "
                                   f"got {type(value).__name__}")
        return cls.from_dict(value)

    def to_dict(self) -> dict:
        """``{name: value}`` in field order."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    def replace(self: P, **changes) -> P:
        return dataclasses.replace(self, **changes)

    @classmethod
    def table(cls) -> list:
        """``[(name, default, reason)]`` of the fields, for documentation and reports."""
        out = []
        for f in dataclasses.fields(cls):
            default = f.default if f.default is not dataclasses.MISSING else None
            out.append((f.name, default, f.metadata.get("doc", "")))
        return out

    # ------------------------------------------------------------ validation helpers

    def _require(self, ok: bool, message: str) -> None:
        if not ok:
            raise InvalidParameter(message)

    def _positive(self, *names: str, allow_none: bool = False, unit: str = "") -> None:
        """Each named field a finite number > 0 (or None when ``allow_none``)."""
        for name in names:
            v = getattr(self, name)
            if v is None and allow_none:
                continue
            ok = isinstance(v, numbers.Real) and not isinstance(v, bool) and math.isfinite(v) and v > 0
            unit_ = f" {unit}" if unit else ""
            auto = " (or None for automatic)" if allow_none else ""
            self._require(ok, f"{self.what} parameter {name!r} must be a number > 0{unit_}{auto}, got {v!r}")

    def _one_of(self, name: str, choices) -> None:
        v = getattr(self, name)
        self._require(v in tuple(choices), f"{self.what} parameter {name!r} must be one of {tuple(choices)}, got {v!r}")
