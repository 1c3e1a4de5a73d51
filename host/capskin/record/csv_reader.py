"""CSV input for replay and joint files: `t` (s), `cap_<name>` (pF), `joint_<name>` (rad).

The header names the columns (any order; other columns are ignored); `#` lines are comments.
A malformed row (wrong field count, not a number, non-finite, time not increasing) is reported
with its line number: with `stop_on_error` the read stops with CsvError, otherwise the row is
skipped and reported through `on_error` (a warning by default). Never silent: a header naming a
column twice, a file with no data rows, a jump in `t` of more than MAX_T_JUMP_S, a byte that is not
UTF-8 (with its line) are errors too; a UTF-8 byte-order mark (Excel's "CSV UTF-8") is accepted.
"""

from __future__ import annotations

import csv
import logging
import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

log = logging.getLogger(__name__)
MAX_T_JUMP_S = 86400.0  # a step in `t` beyond a day is a broken time column, not a pause


class CsvError(ValueError):
    """One problem in a CSV file: `str()` names file, line and problem."""

    def __init__(self, path: str, line: int, problem: str) -> None:
        self.path, self.line, self.problem = path, line, problem
        super().__init__(f"{path}:{line}: {problem}")


@dataclass(frozen=True)
class CsvRow:
    line: int
    t_s: float
    cap_pf: dict[str, float]
    joints_rad: dict[str, float]


@dataclass(frozen=True)
class CsvHeader:
    cap_names: list[str]
    joint_names: list[str]


def _warn(err: CsvError) -> None:
    log.warning("skipped row: %s", err)


def read_header(path: str | Path) -> CsvHeader:
    for item in _iter(path, stop_on_error=True, on_error=_warn, header_only=True):
        assert isinstance(item, CsvHeader)
        return item
    raise CsvError(str(path), 1, "no header row")


def sample_period_s(path: str | Path, n_rows: int = 1000) -> float:
    """The file's sample period: the median time step of its first `n_rows` good rows (s)."""
    steps: list[float] = []
    last = None
    for row in read_csv(path, stop_on_error=False, on_error=lambda err: None):
        if last is not None:
            steps.append(row.t_s - last)
        last = row.t_s
        if len(steps) >= n_rows:
            break
    if not steps:
        raise CsvError(str(path), 0, "fewer than two rows: no sample period")
    steps.sort()
    return round(steps[len(steps) // 2] * 1e6) / 1e6  # whole µs, as a board's period_us


def read_csv(
    path: str | Path, stop_on_error: bool = True, on_error: Callable[[CsvError], None] = _warn
) -> Iterator[CsvRow]:
    """Yield the rows of a capskin CSV file in order."""
    for item in _iter(path, stop_on_error, on_error, header_only=False):
        if isinstance(item, CsvRow):
            yield item


def _iter(path, stop_on_error, on_error, header_only) -> Iterator[CsvRow | CsvHeader]:
    name = str(path)
    try:
        fh = open(path, "rb")
    except OSError as exc:
        raise CsvError(name, 0, f"cannot read: {exc.strerror or exc}") from exc
    with fh:
        reader = csv.reader(_text_lines(fh, name, stop_on_error, on_error))
        n_rows = 0
        header: list[str] | None = None
        cols: list[tuple[int, str, str]] = []
        t_col = -1
        last_t = -math.inf
        for fields in reader:
            line = reader.line_num
            if not fields or fields[0].lstrip().startswith("#"):
                continue
            if header is None:
                header = [f.strip() for f in fields]
                if "t" not in header:
                    raise CsvError(name, line, "header has no `t` column")
                twice = sorted({h for h in header if h and header.count(h) > 1})
                if twice:
                    raise CsvError(name, line, f"header names column {twice[0]!r} twice")
                t_col = header.index("t")
                for i, h in enumerate(header):
                    for prefix, kind in (("cap_", "cap"), ("joint_", "joint")):
                        if h.startswith(prefix) and len(h) > len(prefix):
                            cols.append((i, kind, h[len(prefix) :]))
                if not any(k == "cap" for _, k, _ in cols) and not any(k == "joint" for _, k, _ in cols):
                    raise CsvError(name, line, "header has no cap_<name> or joint_<name> column")
                cap_names = [n for _, k, n in cols if k == "cap"]
                joint_names = [n for _, k, n in cols if k == "joint"]
                # the fields a row is read from: t, the cap_ columns, the joint_ columns
                used = (
                    [t_col] + [i for i, k, _ in cols if k == "cap"] + [i for i, k, _ in cols if k == "joint"]
                )
                yield CsvHeader(cap_names, joint_names)
                if header_only:
                    return
                continue
            try:
                if len(fields) != len(header):
                    raise CsvError(name, line, f"{len(fields)} fields, header has {len(header)}")
                values = _numbers(fields, used)
                if values is None:  # the slow path names the column that is not a finite number
                    values = [_number(name, line, header[i], fields[i]) for i in used]
                t_s = values[0]
                if t_s <= last_t:
                    raise CsvError(name, line, f"t = {t_s} does not increase (previous {last_t})")
                if last_t > -math.inf and t_s - last_t > MAX_T_JUMP_S:
                    raise CsvError(
                        name, line, f"t jumps by {t_s - last_t:.6g} s (previous {last_t}), more than a day"
                    )
                cap = dict(zip(cap_names, values[1 : 1 + len(cap_names)], strict=True))
                joints = dict(zip(joint_names, values[1 + len(cap_names) :], strict=True))
            except CsvError as err:
                if stop_on_error:
                    raise
                on_error(err)
                continue
            last_t = t_s
            n_rows += 1
            yield CsvRow(line, t_s, cap, joints)
        if header is None:
            raise CsvError(name, 1, "no header row")
        if n_rows == 0:
            raise CsvError(name, reader.line_num, "no data rows after the header")


def _text_lines(fh, name: str, stop_on_error: bool, on_error: Callable[[CsvError], None]) -> Iterator[str]:
    """The file's lines as text, decoded one by one so a bad byte is reported with its line."""
    for line, raw in enumerate(fh, 1):
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            err = CsvError(
                name,
                line,
                f"byte 0x{raw[exc.start]:02x} at column {exc.start + 1} is not UTF-8 (save as UTF-8)",
            )
            if stop_on_error:
                raise err from None
            on_error(err)
            text = "\n"  # an empty line: skipped, the line count stays right
        yield text.removeprefix("\ufeff") if line == 1 else text


def _numbers(fields: list[str], used: list[int]) -> list[float] | None:
    """The used fields as floats, or None if one is not a number or not finite (a sum of finite
    values that overflows also gives None: `_number` then finds each finite)."""
    try:
        values = [float(fields[i]) for i in used]
    except ValueError:
        return None
    return values if math.isfinite(sum(values)) else None


def _number(path: str, line: int, column: str, text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise CsvError(path, line, f"column {column}: {text.strip()!r} is not a number") from None
    if not math.isfinite(v):
        raise CsvError(path, line, f"column {column}: {text.strip()!r} is not finite")
    return v
