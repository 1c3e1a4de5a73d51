"""One declaration per configuration field: `setting(default, doc, ...)` on a dataclass field says
its TOML key, its range or choices, its check and its line in `capskin config --example`; the
reader (here), `dumps_config` and the example (config/render.py) are walks over those declarations.

A field no scalar kind fits (a board's sensors, [boards.params], [joints.map]) declares a `Custom`
whose read, dump and example sit together in one class.
"""

from __future__ import annotations

import dataclasses
import math
import re
import typing
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]{0,31}$")
ENDPOINT_RE = re.compile(r"^(tcp|udp|tls|quic|ws|unixsock-stream)/\S+$")
TOPIC_RE = re.compile(r"^(/[A-Za-z_][A-Za-z0-9_]*)+$")
SPEC = "capskin.config"  # the dataclass field metadata key


class _Unset:
    def __repr__(self) -> str:
        return "UNSET"


UNSET: Any = _Unset()  # "not given" (None and () are values)


class ConfigError(ValueError):
    """A configuration problem: `str()` is one line naming file, field and problem."""

    def __init__(self, source: str, where: str, problem: str) -> None:
        self.source, self.where, self.problem = source, where, problem
        super().__init__(f"{source}: {where}: {problem}" if where else f"{source}: {problem}")


class Table:
    """A TOML table being read: typed getters that record which keys were used."""

    def __init__(self, data: dict[str, Any], where: str, source: str) -> None:
        if not isinstance(data, dict):
            raise ConfigError(source, where, "expected a table")
        self.data, self.where, self.source, self.used = data, where, source, set()

    def path(self, key: str) -> str:
        return f"{self.where}.{key}" if self.where else key

    def fail(self, key: str, problem: str) -> ConfigError:
        return ConfigError(self.source, self.path(key), problem)

    def get(self, key: str, kind: type | tuple[type, ...], default: Any) -> Any:
        self.used.add(key)
        if key not in self.data:
            return default
        value = self.data[key]
        kinds = kind if isinstance(kind, tuple) else (kind,)
        if isinstance(value, bool) and bool not in kinds:
            raise self.fail(key, f"expected {_kind_name(kinds)}, got a boolean")
        if not isinstance(value, kinds):
            raise self.fail(key, f"expected {_kind_name(kinds)}, got {type(value).__name__} {value!r}")
        return float(value) if float in kinds and isinstance(value, int) and bool not in kinds else value

    def number(self, key: str, default: float, lo: float, hi: float) -> float:
        value = self.get(key, (int, float), default)
        if not lo <= value <= hi:
            raise self.fail(key, f"{value!r} is out of range [{lo}, {hi}]")
        return float(value)

    def integer(self, key: str, default: int, lo: int, hi: int) -> int:
        value = self.get(key, int, default)
        if not lo <= value <= hi:
            raise self.fail(key, f"{value!r} is out of range [{lo}, {hi}]")
        return value

    def choice(self, key: str, default: str, options: tuple[str, ...]) -> str:
        value = self.get(key, str, default)
        if value not in options:
            raise self.fail(key, f"{value!r} is not one of {', '.join(options)}")
        return value

    def name(self, key: str, default: str | None = None) -> str:
        value = self.get(key, str, default)
        if value is None:
            raise self.fail(key, "is required")
        if not NAME_RE.match(value):
            raise self.fail(key, f"{value!r} is not a name (letters, digits, _; at most 32)")
        return value

    def require(self, key: str) -> Any:
        if key not in self.data:
            raise self.fail(key, "is required")
        return self.data[key]

    def table(self, key: str) -> Table:
        return Table(self.get(key, dict, {}), self.path(key), self.source)

    def tables(self, key: str) -> list[Table]:
        items = self.get(key, list, [])
        return [Table(item, f"{self.path(key)}[{i}]", self.source) for i, item in enumerate(items)]

    def done(self) -> None:
        unknown = sorted(set(self.data) - self.used)
        if unknown:
            raise self.fail(unknown[0], "unknown key (misspelt?)")


def _kind_name(kinds: tuple[type, ...]) -> str:
    if set(kinds) == {int, float}:
        return "a number"
    names = {int: "an integer", float: "a number", str: "a string", bool: "a boolean", dict: "a table"}
    return " or ".join(names.get(k, "a list" if k is list else k.__name__) for k in kinds)


def unique(t: Table, key: str, values: list[Any], what: str) -> None:
    seen: set[Any] = set()
    for v in values:
        if v in seen:
            raise t.fail(key, f"{what} {v!r} appears twice")
        seen.add(v)


# ---- checks of text fields (Spec.check) ----


def _host(t: Table, key: str, default: str) -> str:
    value = t.get(key, str, default)
    if not value or any(c.isspace() for c in value):
        raise t.fail(key, f"{value!r} is not a host name or address")
    return value


def _topic(t: Table, key: str, default: str) -> str:
    value = t.get(key, str, default)
    if not TOPIC_RE.match(value):
        raise t.fail(key, f"{value!r} is not a ROS 2 topic name (/a/b_c)")
    return value


def _topic_or_empty(t: Table, key: str, default: str) -> str:
    value = t.get(key, str, default)
    if value and not TOPIC_RE.match(value):
        raise t.fail(key, f"{value!r} is not a topic name (/a/b_c)")
    return value


def _endpoints(t: Table, key: str, default: tuple[str, ...]) -> tuple[str, ...]:
    raw = t.get(key, list, list(default))
    for i, e in enumerate(raw):
        if not isinstance(e, str) or not ENDPOINT_RE.match(e):
            raise t.fail(f"{key}[{i}]", f"{e!r} is not a Zenoh endpoint (e.g. tcp/127.0.0.1:7447)")
    return tuple(raw)


def _names(t: Table, key: str, default: tuple[str, ...]) -> tuple[str, ...]:
    names = t.get(key, list, list(default))
    for i, n in enumerate(names):
        if not isinstance(n, str) or not NAME_RE.match(n):
            raise t.fail(f"{key}[{i}]", f"{n!r} is not a joint name")
    unique(t, key, names, "joint")
    return tuple(names)


TEXT_CHECKS: dict[str, Callable[[Table, str, Any], Any]] = {
    "host": _host,
    "topic": _topic,
    "topic_or_empty": _topic_or_empty,
    "name": lambda t, key, default: t.name(key, default),
}
LIST_CHECKS: dict[str, Callable[[Table, str, Any], Any]] = {"endpoints": _endpoints, "names": _names}


# ---- declarations ----


class Custom:
    """Read, dump and example of one field that no scalar kind fits (override all three)."""

    def read(self, t: Table, key: str, default: Any, values: dict[str, Any], ctx: dict[str, Any]) -> Any:
        raise NotImplementedError

    def dump(self, value: Any, path: str) -> list[tuple[str | None, dict[str, Any]]]:
        """(table header or None for the owner's own keys, {key: value}) items."""
        raise NotImplementedError

    def example(self, default: Any, path: str) -> list[tuple[str | None, list[str]]]:
        """(table header or None for lines in the owner's table, lines) items for --example."""
        raise NotImplementedError


@dataclass(frozen=True)
class Spec:
    doc: str = ""  # the --example comment: what it is, its unit and choices
    key: str = ""  # TOML key ("" = the attribute's name); "a.b" = key b of subtable [<table>.a]
    lo: float | None = None
    hi: float | None = None
    choices: tuple[str, ...] = ()
    check: str = ""  # a TEXT_CHECKS or LIST_CHECKS name
    example: Any = UNSET  # the value --example shows (UNSET: the default)
    commented: bool = False  # --example shows the line commented out
    custom: Custom | None = None
    default_from: Callable[[dict[str, Any], dict[str, Any]], Any] | None = None  # (values, ctx)
    dump_if: Callable[[Any], bool] | None = None  # write this key only when true of the owner
    required: bool = False


def setting(default: Any = UNSET, doc: str = "", **kw: Any) -> Any:
    """A dataclass field with its configuration declaration (see Spec)."""
    spec = Spec(doc=doc, **kw)
    if isinstance(default, (dict, list)) or dataclasses.is_dataclass(default):
        value = default
        return field(default_factory=lambda: value, metadata={SPEC: spec})
    if default is UNSET:  # required (no default)
        return field(metadata={SPEC: spec})
    return field(default=default, metadata={SPEC: spec})


def declared(cls: type) -> list[tuple[dataclasses.Field, Spec, Any]]:
    """(field, spec, resolved type) of every declared field of a config dataclass, in order."""
    hints = typing.get_type_hints(cls)
    return [(f, f.metadata[SPEC], hints[f.name]) for f in dataclasses.fields(cls) if SPEC in f.metadata]


def default_of(f: dataclasses.Field) -> Any:
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return None


def split_key(f: dataclasses.Field, spec: Spec) -> tuple[str, str]:
    """(subtable or "", key) of a field in its owner's table."""
    sub, _, key = (spec.key or f.name).rpartition(".")
    return sub, key


# ---- reading ----


def read(t: Table, cls: type, ctx: dict[str, Any] | None = None, **given: Any) -> Any:
    """cls from table t: every declared field read by its declaration (custom ones last, so they see
    the plain values); `given` fields are the caller's. Unknown keys are refused."""
    ctx = ctx or {}
    values: dict[str, Any] = dict(given)
    subs: dict[str, Table] = {}
    plain = [d for d in declared(cls) if d[1].custom is None]
    custom = [d for d in declared(cls) if d[1].custom is not None]
    for f, spec, kind in plain + custom:
        if f.name in given:
            continue
        sub, key = split_key(f, spec)
        if sub and sub not in subs:
            subs[sub] = t.table(sub)
        table = subs[sub] if sub else t
        default = spec.default_from(values, ctx) if spec.default_from else default_of(f)
        values[f.name] = _read_value(table, key, kind, default, spec, values, ctx)
    obj = cls(**values)
    check = getattr(cls, "toml_check", None)
    if check is not None:  # rules across keys, after each key passed its own check
        check(obj, t)
    for sub_table in subs.values():
        sub_table.done()
    t.done()
    return obj


def _read_value(
    t: Table, key: str, kind: Any, default: Any, spec: Spec, values: dict[str, Any], ctx: dict[str, Any]
) -> Any:
    if spec.custom is not None:
        return spec.custom.read(t, key, default, values, ctx)
    if spec.required:
        t.require(key)
    if dataclasses.is_dataclass(kind):
        return read(t.table(key), kind, ctx)
    if kind is bool:
        return t.get(key, bool, default)
    if kind is int:
        return t.integer(key, default, int(spec.lo), int(spec.hi))  # type: ignore[arg-type]
    if kind is float:
        return t.number(key, default, spec.lo, spec.hi)  # type: ignore[arg-type]
    if kind is str:
        if spec.choices:
            return t.choice(key, default, spec.choices)
        if spec.check:
            return TEXT_CHECKS[spec.check](t, key, default)
        return t.get(key, str, default)
    if spec.check in LIST_CHECKS:
        return LIST_CHECKS[spec.check](t, key, default)
    raise TypeError(f"{key}: no reader for {kind!r}; declare a Custom")


def finite_pair(r: Any) -> bool:
    return (
        isinstance(r, list)
        and len(r) == 2
        and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in r)
        and math.isfinite(r[0])
        and math.isfinite(r[1])
        and r[0] < r[1]
    )
