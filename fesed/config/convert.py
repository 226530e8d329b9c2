"""Type-driven conversion of TOML tables into the frozen case dataclasses.

Conversion and validation are one pass: a value is converted by its field's annotated type
and then checked against the field's rule (see :mod:`fesed.config.spec`). Every refusal is a
:class:`CaseError` naming the dotted key, the value and what is allowed.
"""

import dataclasses
import math
import types
import typing

from fesed.config.errors import MISSING, CaseError


def _type_name(tp):
    names = {float: "a number", int: "an integer", bool: "true or false", str: "a string"}
    if tp in names:
        return names[tp]
    origin = typing.get_origin(tp)
    if origin is tuple:
        args = typing.get_args(tp)
        return f"a list of {len(args)} {_type_name(args[0]).removeprefix('a ').removeprefix('an ')}s"
    if origin is dict:
        return "a table"
    if dataclasses.is_dataclass(tp):
        return "a table"
    return str(tp)


def _convert_scalar(value, tp, key, file):
    ok = False
    if tp is float:
        ok = isinstance(value, (int, float)) and not isinstance(value, bool)
        if ok:
            value = float(value)
            if not math.isfinite(value):
                raise CaseError(file, key, value, "must be a finite number")
    elif tp is int:
        ok = isinstance(value, int) and not isinstance(value, bool)
    elif tp is bool:
        ok = isinstance(value, bool)
    elif tp is str:
        ok = isinstance(value, str)
    if not ok:
        raise CaseError(file, key, value, f"must be {_type_name(tp)}", reason="wrong type")
    return value


def convert_value(value, tp, key, file):
    """Convert one TOML value to the annotated type ``tp``."""
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        return convert_value(value, args[0], key, file)
    if origin is tuple:
        args = typing.get_args(tp)
        if not isinstance(value, list) or len(value) != len(args):
            raise CaseError(file, key, value, f"must be {_type_name(tp)}", reason="wrong type")
        return tuple(convert_value(v, a, f"{key}[{i}]", file) for i, (v, a) in enumerate(zip(value, args)))
    if origin is dict:
        if not isinstance(value, dict):
            raise CaseError(file, key, value, "must be a table", reason="wrong type")
        kt, vt = typing.get_args(tp)
        return {str(k): convert_value(v, vt, f"{key}.{k}", file) for k, v in value.items()}
    if dataclasses.is_dataclass(tp):
        return build_dataclass(tp, value, key, file)
    if tp is typing.Any:
        return value
    return _convert_scalar(value, tp, key, file)


def build_dataclass(cls, raw, key, file):
    """Build the frozen dataclass ``cls`` from the TOML table ``raw`` found at ``key``.

    Unknown keys, missing required keys, wrong types and values outside a field's rule are
    refused with a :class:`CaseError`.
    """
    where = f"[{key}]" if key else "the top level"
    if not isinstance(raw, dict):
        raise CaseError(file, key, raw, f"must be a table of {', '.join(_field_names(cls))}",
                        reason="wrong type")
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init and not f.metadata.get("internal")}
    for k in raw:
        if k not in fields:
            raise CaseError(file, _join(key, k), raw[k],
                            f"{where} has the keys {', '.join(fields)}", reason="unknown key")
    hints = typing.get_type_hints(cls)
    kwargs = {}
    for name, f in fields.items():
        sub = _join(key, name)
        if name not in raw:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                doc = f.metadata.get("doc", "")
                raise CaseError(file, sub, MISSING, f"{where} needs '{name}'" + (f" ({doc})" if doc else ""),
                                reason="missing key")
            continue
        conv = f.metadata.get("convert")
        value = conv(raw[name], sub, file) if conv else convert_value(raw[name], hints[name], sub, file)
        rule = f.metadata.get("rule")
        if rule is not None and value is not None and not rule.accepts(value):
            doc = f.metadata.get("doc", "")
            raise CaseError(file, sub, raw[name], rule.describe(f.metadata.get("unit", "")) + (f" ({doc})" if doc else ""))
        kwargs[name] = value
    return cls(**kwargs)


def _field_names(cls):
    return [f.name for f in dataclasses.fields(cls) if f.init and not f.metadata.get("internal")]


def _join(key, name):
    return f"{key}.{name}" if key else name
