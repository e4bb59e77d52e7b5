"""Typed YAML → dataclass validation that reports every problem at once.

Config and choreography files are described by dataclasses whose fields carry their doc, unit and
bounds (`spec`). `parse` walks the raw YAML against them and records each problem on the `Source`
with its line and key path instead of stopping at the first; a field that fails falls back to its
default (or None) so that checks further on can still run.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import types
import typing
from dataclasses import MISSING
from typing import Any, Literal, get_args, get_origin

from robotd.core.names import closest, did_you_mean, suggestion
from robotd.core.yamlio import KeyPath, Kind, Source


class _Invalid:
    def __repr__(self) -> str:
        return "INVALID"


INVALID: Any = _Invalid()


class Choice(str):
    """A string field type whose allowed values are known only at run time (a `Literal`'s are
    fixed when the class is written): a subclass defines `allowed()`, e.g. the track kinds
    registered (robotd.solver.tracks.registry)."""

    @classmethod
    def allowed(cls) -> tuple[str, ...]:
        raise NotImplementedError


def _allowed(tp: Any) -> tuple | None:
    """The values a Literal or a Choice allows (None: neither)."""
    if get_origin(tp) is Literal:
        return get_args(tp)
    if isinstance(tp, type) and issubclass(tp, Choice):
        return tuple(tp.allowed())
    return None


def spec(default: Any = MISSING, *, doc: str, unit: str = "", ge: float | None = None,
         gt: float | None = None, le: float | None = None, lt: float | None = None,
         min_len: int | None = None, max_len: int | None = None, max_len_name: str = "",
         factory: Any = MISSING) -> Any:
    """A dataclass field with its documentation and bounds (checked by `parse`). `max_len` bounds
    a list's items or a mapping's entries (`max_len_name`: the limit in robotd.core.bounds)."""
    meta = {"doc": doc, "unit": unit, "ge": ge, "gt": gt, "le": le, "lt": lt, "min_len": min_len,
            "max_len": max_len, "max_len_name": max_len_name}
    if factory is not MISSING:
        return dataclasses.field(default_factory=factory, metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


@functools.cache
def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def describe(tp: Any) -> str:
    """How a type is described to a user in 'expected …'."""
    origin, args = get_origin(tp), get_args(tp)
    if tp is float:
        return "a number"
    if tp is int:
        return "an integer"
    if tp is bool:
        return "true or false"
    if tp is str:
        return "a string"
    if _allowed(tp) is not None:
        return "one of " + ", ".join(repr(a) for a in _allowed(tp))
    if origin in (typing.Union, types.UnionType):
        inner = [describe(a) for a in args if a is not type(None)]
        return " or ".join(inner) + (" or null" if type(None) in args else "")
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return f"a list of {_plural(args[0])}"
        return f"a list of {len(args)} {_plural(args[0])}"
    if origin is list:
        return f"a list of {_plural(args[0])}"
    if origin is dict:
        return f"a mapping of names to {_plural(args[1])}"
    if dataclasses.is_dataclass(tp):
        return "a mapping with keys " + ", ".join(f.name for f in dataclasses.fields(tp))
    return getattr(tp, "__name__", str(tp))


def _plural(tp: Any) -> str:
    d = describe(tp)
    for article in ("a ", "an "):
        if d.startswith(article):
            d = d[len(article):]
            return d if d.endswith("s") else (d[:-1] + "ies" if d.endswith("y") else d + "s")
    return d


def _bounds(meta: dict, value: float, path: KeyPath, src: Source) -> bool:
    unit = f" {meta['unit']}" if meta.get("unit") else ""
    checks = [("ge", lambda b: value >= b, "≥"), ("gt", lambda b: value > b, ">"),
              ("le", lambda b: value <= b, "≤"), ("lt", lambda b: value < b, "<")]
    for key, ok, sym in checks:
        bound = meta.get(key)
        if bound is not None and not ok(bound):
            src.problem(path, "out of range", value, f"a value {sym} {bound:g}{unit}")
            return False
    return True


def _parse_union(tp: Any, raw: Any, path: KeyPath, src: Source, meta: dict) -> Any:
    args = get_args(tp)
    if raw is None and type(None) in args:
        return None
    options = [a for a in args if a is not type(None)]
    if len(options) == 1:
        return parse_value(options[0], raw, path, src, meta)
    for option in options:  # first option whose shape matches
        if _shape_matches(option, raw):
            return parse_value(option, raw, path, src, meta)
    src.problem(path, "wrong type", raw, describe(tp))
    return INVALID


def _parse_literal(tp: Any, raw: Any, path: KeyPath, src: Source) -> Any:
    args = _allowed(tp)
    if isinstance(raw, int) and not isinstance(raw, bool) and all(
            isinstance(a, float) for a in args):
        raw = float(raw)  # `protocol: 2` means 2.0
    if raw in args and type(raw) in {type(a) for a in args}:
        return raw
    src.problem(path, "not an allowed value", raw, describe(tp) + did_you_mean(
        raw, [a for a in args if isinstance(a, str)]))
    return INVALID


def _parse_scalar(tp: type, raw: Any, path: KeyPath, src: Source, meta: dict) -> Any:
    """A bool, int, float or str."""
    if tp is bool:
        if isinstance(raw, bool):
            return raw
        src.problem(path, "wrong type", raw, "true or false")
        return INVALID
    if tp is int:
        if isinstance(raw, int) and not isinstance(raw, bool):
            return raw if _bounds(meta, raw, path, src) else INVALID
        src.problem(path, "wrong type", raw, "an integer")
        return INVALID
    if tp is float:
        if isinstance(raw, int | float) and not isinstance(raw, bool):
            value = float(raw)
            if not math.isfinite(value):
                src.problem(path, "must be finite", raw, "a finite number")
                return INVALID
            return value if _bounds(meta, value, path, src) else INVALID
        src.problem(path, "wrong type", raw, "a number")
        return INVALID
    if isinstance(raw, str) and raw.strip():
        return raw
    src.problem(path, "wrong type" if not isinstance(raw, str) else "empty", raw, "a string")
    return INVALID


def _parse_sequence(tp: Any, raw: Any, path: KeyPath, src: Source, meta: dict) -> Any:
    """A tuple (fixed or `tuple[X, ...]`) or a list."""
    origin, args = get_origin(tp), get_args(tp)
    if not isinstance(raw, list):
        src.problem(path, "wrong type", raw, describe(tp))
        return INVALID
    fixed = origin is tuple and not (len(args) == 2 and args[1] is Ellipsis)
    if fixed and len(raw) != len(args):
        src.problem(path, "wrong length", raw, describe(tp))
        return INVALID
    if meta.get("min_len") is not None and len(raw) < meta["min_len"]:
        src.problem(path, "too few items", raw, f"at least {meta['min_len']}")
        return INVALID
    if _too_long(raw, path, src, meta):
        return INVALID
    item_types = args if fixed else [args[0]] * len(raw)
    elem_meta = {k: v for k, v in meta.items() if k not in ("min_len", "max_len")}
    out = [parse_value(t, r, path + (i,), src, elem_meta)
           for i, (t, r) in enumerate(zip(item_types, raw, strict=True))]
    if any(o is INVALID for o in out):
        return INVALID
    return tuple(out) if origin is tuple else out


def _parse_dict(tp: Any, raw: Any, path: KeyPath, src: Source, meta: dict) -> Any:
    """A dict of names (the entries that parsed, when some did not)."""
    args = get_args(tp)
    if raw is None:
        return {}
    if not isinstance(raw, dict):
        src.problem(path, "wrong type", raw, describe(tp))
        return INVALID
    if _too_long(raw, path, src, meta):
        return INVALID
    meta = {k: v for k, v in meta.items() if k != "max_len"}
    out = {}
    ok = True
    for key, value in raw.items():
        if not isinstance(key, str):
            src.problem(path + (str(key),), "names must be strings", key, "a string")
            ok = False
            continue
        parsed = parse_value(args[1], value, path + (key,), src, meta)
        ok &= parsed is not INVALID
        out[key] = parsed
    return out if ok else {k: v for k, v in out.items() if v is not INVALID}


def parse_value(tp: Any, raw: Any, path: KeyPath, src: Source, meta: dict | None = None) -> Any:
    """Convert `raw` to type `tp`, recording problems on `src`. Returns INVALID on failure."""
    meta = meta or {}
    origin = get_origin(tp)
    if tp is Any:
        return raw
    if origin in (typing.Union, types.UnionType):
        return _parse_union(tp, raw, path, src, meta)
    if _allowed(tp) is not None:  # a Literal or a Choice
        return _parse_literal(tp, raw, path, src)
    if tp in (bool, int, float, str):
        return _parse_scalar(tp, raw, path, src, meta)
    if origin in (tuple, list):
        return _parse_sequence(tp, raw, path, src, meta)
    if origin is dict:
        return _parse_dict(tp, raw, path, src, meta)
    if dataclasses.is_dataclass(tp):
        return parse(tp, raw, path, src)
    raise TypeError(f"schema type not supported: {tp!r}")


def _too_long(raw: list | dict, path: KeyPath, src: Source, meta: dict) -> bool:
    bound = meta.get("max_len")
    if bound is None or len(raw) <= bound:
        return False
    what = "entries" if isinstance(raw, dict) else "items"
    name = f": limits.{meta['max_len_name']}" if meta.get("max_len_name") else ""
    src.problem(path, f"too many {what}", Kind(raw), f"at most {bound}{name}")
    return True


def _shape_matches(tp: Any, raw: Any) -> bool:
    origin = get_origin(tp)
    if dataclasses.is_dataclass(tp) or origin is dict:
        return isinstance(raw, dict)
    if origin in (list, tuple):
        return isinstance(raw, list)
    if tp is str:
        return isinstance(raw, str)
    if tp in (int, float):
        return isinstance(raw, int | float) and not isinstance(raw, bool)
    return tp is bool and isinstance(raw, bool)


def parse(cls: type, raw: Any, path: KeyPath, src: Source) -> Any:
    """Build dataclass `cls` from a YAML mapping. Unknown keys and missing required keys are errors;
    a field that fails validation takes its default (None when required) and the problem is kept."""
    if raw is None:
        raw = {}
    if not isinstance(raw, dict):
        # the whole document not a mapping: a file that is not a config at all (/etc/passwd),
        # described, not shown
        src.problem(path, "wrong type", raw if path else Kind(raw), "a mapping")
        return INVALID
    fields = {f.name: f for f in dataclasses.fields(cls)}
    misspelt: set[str] = set()  # fields a typo stands for: no second line saying they are missing
    for key in raw:
        if key not in fields:
            unused = [name for name in fields if name not in raw]
            close = closest(str(key), unused, ignore_case=False) or \
                closest(str(key), fields, ignore_case=False)
            if close is not None:
                misspelt.add(close)
            src.problem(path + (str(key),), "unknown key", key if src.echo else ...,
                        "one of " + ", ".join(fields) + suggestion(close))
    hints = _hints(cls)
    values: dict[str, Any] = {}
    for name, f in fields.items():
        if name in raw:
            value = parse_value(hints[name], raw[name], path + (name,), src, dict(f.metadata))
            if value is not INVALID:
                values[name] = value
                continue
        elif f.default is MISSING and f.default_factory is MISSING and name not in misspelt:
            src.problem(path + (name,), "missing required key",
                        expected=f"{describe(hints[name])}: {f.metadata.get('doc', '')}")
        default = _field_default(f)
        values[name] = None if default is MISSING else default
    obj = cls(**values)
    return obj


def key_names(cls: type) -> frozenset[str]:
    """Every key name of `cls` and the dataclasses inside it (what a key path may show of a file
    that must not be echoed)."""
    names: set[str] = set()
    todo, seen = [cls], set()
    while todo:
        c = todo.pop()
        if c in seen:
            continue
        seen.add(c)
        hints = _hints(c)
        for f in dataclasses.fields(c):
            names.add(f.name)
            inner = _inner_dataclass(hints[f.name])
            if inner is not None:
                todo.append(inner)
    return frozenset(names)


def reference(cls: type, prefix: str = "") -> list[tuple[str, str, str, str, str]]:
    """Rows (key path, type, unit, default, doc) documenting every key of `cls`, for the docs."""
    rows = []
    hints = _hints(cls)
    for f in dataclasses.fields(cls):
        tp = hints[f.name]
        key = f"{prefix}{f.name}"
        value = _field_default(f)
        default = "required" if value is MISSING else _default_text(value)
        inner = _inner_dataclass(tp)
        rows.append((key, describe(tp) if inner is None else "mapping", f.metadata.get("unit", ""),
                     default, f.metadata.get("doc", "")))
        if inner is not None:
            sub_prefix = key + (".<name>." if get_origin(_strip_optional(tp)) is dict else
                                "[]." if get_origin(_strip_optional(tp)) is list else ".")
            rows.extend(reference(inner, sub_prefix))
    return rows


def _field_default(f: dataclasses.Field) -> Any:
    """A field's default value, or MISSING when the key is required."""
    if f.default is not MISSING:
        return f.default
    if f.default_factory is not MISSING:
        return f.default_factory()
    return MISSING


def _default_text(value: Any) -> str:
    """A default as the reference shows it. A nested mapping's default names only the keys it
    sets otherwise than their own defaults (`{kp: 25.0, kd: 10.0}`); one that sets none is its
    keys' own defaults, listed in the rows below it."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type) and not _overrides(value):
        return "the defaults of its keys"
    return _flow(value)


def _overrides(value: Any) -> list[tuple[str, Any]]:
    """The keys of a dataclass value that differ from their fields' defaults (or are required)."""
    out = []
    for f in dataclasses.fields(value):
        own, default = getattr(value, f.name), _field_default(f)
        if default is MISSING or own != default:
            out.append((f.name, own))
    return out


def _flow(value: Any) -> str:
    """A value in one line: a dataclass as `{key: value, ...}` of the keys it sets."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return "{" + ", ".join(f"{k}: {_flow(v)}" for k, v in _overrides(value)) + "}"
    return "—" if value is None else repr(value)


def _strip_optional(tp: Any) -> Any:
    if get_origin(tp) in (typing.Union, types.UnionType):
        options = [a for a in get_args(tp) if a is not type(None)]
        if len(options) == 1:
            return options[0]
    return tp


def _inner_dataclass(tp: Any) -> type | None:
    tp = _strip_optional(tp)
    if dataclasses.is_dataclass(tp):
        return tp  # type: ignore[return-value]
    origin, args = get_origin(tp), get_args(tp)
    if origin is dict and dataclasses.is_dataclass(args[1]):
        return args[1]
    if origin is list and dataclasses.is_dataclass(args[0]):
        return args[0]
    return None
