"""CSV reader: columns by header, malformed rows reported with their line, stop or continue."""

from __future__ import annotations

import pytest
from capskin.record.csv_reader import CsvError, read_csv, read_header
from hypothesis import given, settings
from hypothesis import strategies as st


def test_reads_columns_in_any_order(tmp_path):
    f = tmp_path / "a.csv"
    f.write_text("# comment\njoint_q1,t,cap_s0,note\n0.5,0.0,12.5,x\n0.6,0.01,12.75,y\n")
    rows = list(read_csv(f))
    assert [r.t_s for r in rows] == [0.0, 0.01]
    assert rows[1].cap_pf == {"s0": 12.75} and rows[1].joints_rad == {"q1": 0.6} and rows[1].line == 4
    assert read_header(f).cap_names == ["s0"]


BAD = [
    ("0.02,abc\n", "column cap_s0: 'abc' is not a number"),
    ("0.02\n", "1 fields, header has 2"),
    ("0.0,1.0\n", "t = 0.0 does not increase (previous 0.01)"),
    ("0.02,inf\n", "column cap_s0: 'inf' is not finite"),
]


@pytest.mark.parametrize("row,problem", BAD)
def test_bad_row_stops_with_line_number(tmp_path, row, problem):
    f = tmp_path / "b.csv"
    f.write_text("t,cap_s0\n0.0,1.0\n0.01,2.0\n" + row + "0.03,3.0\n")
    with pytest.raises(CsvError) as info:
        list(read_csv(f))
    assert str(info.value) == f"{f}:4: {problem}"
    errors: list[CsvError] = []
    rows = list(read_csv(f, stop_on_error=False, on_error=errors.append))
    assert [r.t_s for r in rows] == [0.0, 0.01, 0.03] and [e.line for e in errors] == [4]


def test_bad_header_and_missing_file(tmp_path):
    f = tmp_path / "h.csv"
    f.write_text("time,cap_s0\n")
    with pytest.raises(CsvError, match="no `t` column"):
        list(read_csv(f))
    with pytest.raises(CsvError, match="cannot read"):
        list(read_csv(tmp_path / "none.csv"))


@settings(max_examples=50, deadline=None)
@given(vals=st.lists(st.floats(-1e6, 1e6, allow_nan=False), min_size=1, max_size=40))
def test_values_round_trip(tmp_path_factory, vals):
    f = tmp_path_factory.mktemp("c") / "r.csv"
    f.write_text("t,cap_a\n" + "".join(f"{i * 0.01!r},{v!r}\n" for i, v in enumerate(vals)))
    assert [r.cap_pf["a"] for r in read_csv(f)] == vals


@settings(max_examples=40, deadline=None)
@given(
    period_us=st.integers(min_value=100, max_value=500_000),
    n=st.integers(min_value=3, max_value=300),
    gaps=st.sets(st.integers(min_value=1, max_value=299), max_size=40),
)
def test_sample_period_is_the_step_despite_a_minority_of_lost_rows(tmp_path_factory, period_us, n, gaps):
    """The median step: rows lost here and there (fewer than a third) do not change it."""
    from capskin.record.csv_reader import sample_period_s

    gaps = {g for g in gaps if g < n - 1}
    if 3 * len(gaps) >= n - 1:
        gaps = set()
    f = tmp_path_factory.mktemp("period") / "p.csv"
    rows = [f"{k * period_us / 1e6!r},20.0" for k in range(n) if k not in gaps]
    f.write_text("t,cap_s0\n" + "\n".join(rows) + "\n")
    assert sample_period_s(f) == period_us / 1e6


FIELD = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.sampled_from(["1e308", "-1e308", "abc", "", " 2.5 ", "nan", "-inf", "0x10", "1_0"]),
)


@settings(max_examples=200, deadline=None)
@given(st.lists(FIELD, min_size=3, max_size=3))
def test_a_row_reads_as_each_field_alone_says(tmp_path_factory, texts):
    """The row's one-pass parse agrees with the field-by-field rule: every value as float() reads
    it, or the first column (t, cap_a, joint_q) that is not a finite number named."""
    f = tmp_path_factory.mktemp("fields") / "r.csv"
    f.write_text("cap_a,joint_q,t\n" + f"{texts[1]},{texts[2]},{texts[0]}\n")
    expected, problem = [], None
    for column, text in zip(("t", "cap_a", "joint_q"), texts, strict=True):
        try:
            v = float(text)
        except ValueError:
            problem = f"column {column}: {text.strip()!r} is not a number"
            break
        if v != v or v in (float("inf"), float("-inf")):
            problem = f"column {column}: {text.strip()!r} is not finite"
            break
        expected.append(v)
    if problem is None:
        (row,) = read_csv(f)
        assert (row.t_s, row.cap_pf, row.joints_rad) == (expected[0], {"a": expected[1]}, {"q": expected[2]})
    else:
        with pytest.raises(CsvError) as info:
            list(read_csv(f))
        assert info.value.problem == problem
