"""The packed rows a recording session keeps (:mod:`pter_lab.recorded_rows`): they read back as
the list of tuples they replace, and hold 8 bytes a number."""

from __future__ import annotations

import math
import tracemalloc

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pter_lab.recorded_rows import Rows
from pter_lab.scenario import Scenario
from pter_lab.session import HAND_COLUMNS, RECORD_EXTRA, TRACE_COLUMNS, Session
from tests.conftest import REPO

WIDTH = 5
numbers = st.floats(allow_nan=True, allow_infinity=True, width=64)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(*[numbers] * WIDTH), max_size=30))
def test_rows_read_back_as_the_tuples_appended(rows):
    r = Rows(WIDTH)
    for row in rows:
        r.append(row)
    assert len(r) == len(rows) and bool(r) == bool(rows)
    for got, want in zip(r, rows, strict=True):
        assert all(a == b or (math.isnan(a) and math.isnan(b)) for a, b in zip(got, want, strict=True))
    table = np.array(r)
    assert table.shape == (len(rows), WIDTH)
    np.testing.assert_array_equal(table, np.asarray(rows, dtype=float).reshape(-1, WIDTH))
    assert r == rows  # NaN equal to NaN, as two runs that agree hold it in the same places
    if rows:
        assert np.array_equal(r[-1], rows[-1], equal_nan=True) and np.array_equal(r[0], rows[0], equal_nan=True)
    else:
        assert r == Rows(WIDTH) and not r


def test_rows_refuse_a_row_of_another_width_and_stay_fixed_while_their_table_lives():
    r = Rows(3)
    r.append((1.0, 2.0, 3.0))
    with pytest.raises(ValueError, match="a row of 2 numbers, expected 3"):
        r.append((1.0, 2.0))
    with pytest.raises(IndexError):
        r[1]
    t = r.table()
    assert not t.flags.writeable and t.shape == (1, 3)
    with pytest.raises(BufferError):  # the table shares the rows' memory: they cannot grow under it
        r.append((4.0, 5.0, 6.0))
    del t
    r.append((4.0, 5.0, 6.0))
    assert r[1] == (4.0, 5.0, 6.0) and r[-2] == (1.0, 2.0, 3.0)
    with pytest.raises(TypeError):  # a row with a bad number is not added at all (no part of it shifts the rest)
        r.append((7.0, None, 9.0))
    r.append((10.0, 11.0, 12.0))
    assert len(r) == 3 and r[-2] == (4.0, 5.0, 6.0) and r[-1] == (10.0, 11.0, 12.0)
    a, b = Rows(3), Rows(3)
    for x in (a, b):
        x.append((math.nan, -0.0, 1.0))
    assert a == b and a != Rows(3) and a == [(math.nan, 0.0, 1.0)]


def test_a_recording_session_holds_8_bytes_a_number():
    """A row was a tuple of floats in a list: ~1.1 KB for its 35 numbers."""
    sc = Scenario.from_yaml(REPO / "scenarios" / "guided_square.yaml")
    s = Session.from_scenario(sc, record=True)
    s.run(10)
    tracemalloc.start()
    before = tracemalloc.get_traced_memory()[0]
    s.run(4000)
    grown = tracemalloc.get_traced_memory()[0] - before
    tracemalloc.stop()
    width = len(TRACE_COLUMNS) + len(RECORD_EXTRA) + len(HAND_COLUMNS)
    assert s.rows.width == width and len(s.rows) == 4010
    assert grown / 4000 < 1.25 * 8 * width, grown / 4000  # (the array's growth reserve: under 1/8 more)
