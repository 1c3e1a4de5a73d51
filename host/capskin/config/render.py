"""Writing what the declarations (config/fields.py) describe: a config as TOML tables for
`dumps_config`, and the commented tables of `capskin config --example`."""

from __future__ import annotations

import dataclasses
from typing import Any

from capskin.config.fields import UNSET, declared, default_of, split_key

COMMENT_COLUMN = 30  # example comments start here, continuation lines too


def toml_string(v: str) -> str:
    """A TOML basic string: quote, backslash and control characters escaped, the rest as is."""
    out = []
    for ch in v:
        if ch in '"\\':
            out.append("\\" + ch)
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04X}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return toml_string(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


Tables = list[tuple[str | None, Any]]  # (header or None: the owner's own table, items or lines)


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


def tables_of(obj: Any, path: str) -> Tables:
    """obj as TOML tables: ([path], its own keys), then its subtables; each declared field once."""
    own: dict[str, Any] = {}
    subs: dict[str, dict[str, Any]] = {}
    later: Tables = []
    for f, spec, kind in declared(type(obj)):
        if spec.dump_if is not None and not spec.dump_if(obj):
            continue
        value = getattr(obj, f.name)
        sub, key = split_key(f, spec)
        if spec.custom is not None:
            for header, items in spec.custom.dump(value, path):
                if header is None:
                    own.update(items)
                else:
                    later.append((header, items))
        elif dataclasses.is_dataclass(kind):
            later += tables_of(value, _join(path, key))
        else:
            subs.setdefault(sub, own if not sub else {})[key] = value
    out: Tables = [(f"[{path}]" if path else None, own)]
    out += [(f"[{_join(path, s)}]", items) for s, items in subs.items() if s]
    return out + later


def plain_items(obj: Any) -> dict[str, Any]:
    """The own keys of a table without subtables (a sensor, a joint map)."""
    return tables_of(obj, "")[0][1]


def doc_lines(doc: str) -> list[str]:
    return [f"# {line}".rstrip() for line in doc.strip().splitlines()]


def example_line(key: str, value: Any, doc: str = "", commented: bool = False) -> str:
    """`key = value` with its doc as a comment from COMMENT_COLUMN (continued below it); commented:
    the line is shown but not set (`# key = value`)."""
    line = f"{'# ' if commented else ''}{key} = {toml_value(value)}"
    if not doc:
        return line
    first, *rest = doc.splitlines()
    out = [line.ljust(COMMENT_COLUMN - 1) + " # " + first]
    out += [" " * COMMENT_COLUMN + "# " + r for r in rest]
    return "\n".join(out)


def example_items(cls: type, values: dict[str, Any] | None = None) -> list[str]:
    """The own lines of cls's table in --example, `values` replacing the shown values."""
    return example_tables(cls, "", values)[0][1]


def example_tables(cls: type, path: str, values: dict[str, Any] | None = None) -> Tables:
    """cls's table for --example: header with the table's doc, each field's line, its subtables."""
    values = values or {}
    own: list[str] = []
    subs: dict[str, list[str]] = {}
    later: Tables = []
    for f, spec, kind in declared(cls):
        sub, key = split_key(f, spec)
        shown = values.get(f.name, spec.example if spec.example is not UNSET else default_of(f))
        if spec.custom is not None:
            for header, lines in spec.custom.example(shown, path):
                if header is None:
                    own += lines
                else:
                    later.append((header, lines))
        elif dataclasses.is_dataclass(kind):
            later += example_tables(kind, _join(path, key))
        else:
            line = example_line(
                key, list(shown) if isinstance(shown, tuple) else shown, spec.doc, spec.commented
            )
            (subs.setdefault(sub, []) if sub else own).append(line)
    header = f"[{path}]" if path else None
    docs = getattr(cls, "TOML_TABLES", {})
    out: Tables = [(header, (doc_lines(getattr(cls, "TOML_DOC", "")) + [header] if header else []) + own)]
    for s, lines in subs.items():
        sub_header = f"[{_join(path, s)}]"
        out.append((sub_header, doc_lines(docs.get(s, "")) + [sub_header] + lines))
    return out + later
