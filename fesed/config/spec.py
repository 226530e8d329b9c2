"""Declarative parameter specifications for the case dataclasses.

Every configurable field is declared with :func:`param`, which records its unit, a one-line
description and the rule its value must satisfy. The loader uses these to convert TOML
values and to word its error messages; the defaults live here, beside the code (pyro2
style), and a case file only overrides them.
"""

import dataclasses
import math


@dataclasses.dataclass(frozen=True)
class Interval:
    """Allowed real range ``lo < x < hi`` (each end open or closed)."""

    lo: float = -math.inf
    hi: float = math.inf
    lo_closed: bool = False
    hi_closed: bool = False

    def accepts(self, x):
        if isinstance(x, tuple):
            return all(self.accepts(v) for v in x)
        above = x >= self.lo if self.lo_closed else x > self.lo
        below = x <= self.hi if self.hi_closed else x < self.hi
        return above and below and not math.isnan(x)

    def describe(self, unit=""):
        u = f" {unit}" if unit else ""
        lo = "[" if self.lo_closed else "("
        hi = "]" if self.hi_closed else ")"
        if self.hi == math.inf and self.lo != -math.inf:
            return f"must be {'>=' if self.lo_closed else '>'} {self.lo:g}{u}"
        if self.lo == -math.inf and self.hi != math.inf:
            return f"must be {'<=' if self.hi_closed else '<'} {self.hi:g}{u}"
        return f"must lie in {lo}{self.lo:g}, {self.hi:g}{hi}{u}"


@dataclasses.dataclass(frozen=True)
class OneOf:
    """Allowed values from a fixed set of names."""

    names: tuple

    def accepts(self, x):
        return x in self.names

    def describe(self, unit=""):
        return "must be one of " + ", ".join(repr(n) for n in self.names)


POSITIVE = Interval(0.0, math.inf)
NON_NEGATIVE = Interval(0.0, math.inf, lo_closed=True)
AT_LEAST_ONE = Interval(1, math.inf, lo_closed=True)


def param(default=dataclasses.MISSING, *, unit="", doc="", rule=None, factory=None,
          convert=None):
    """A dataclass field with its unit, description and validity rule.

    ``convert(raw, key, file)``, when given, replaces the loader's type-driven conversion
    (used for tagged unions such as the particle arrangement and for the effect table).
    """
    meta = {"unit": unit, "doc": doc, "rule": rule, "convert": convert}
    if factory is not None:
        return dataclasses.field(default_factory=factory, metadata=meta)
    return dataclasses.field(default=default, metadata=meta)
