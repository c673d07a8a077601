"""The one CSV reader (origami_haptics._util.tables): columns by name with a header, by position without one;
unknown, missing and repeated names are errors; every error names the file, the row and the column."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from origami_haptics._util.tables import read_table
from origami_haptics.errors import OrigamiHapticsError, TableError

COLS = (("x_mm", "x"), ("y_mm", "y"), ("z_mm", "z"), ("theta_deg", "theta"))


@settings(max_examples=40, deadline=None)
@given(perm=st.permutations(range(4)), alias=st.lists(st.booleans(), min_size=4, max_size=4),
       upper=st.booleans(), values=st.lists(st.floats(-1e3, 1e3), min_size=8, max_size=8))
def test_any_column_order_reads_the_same(tmp_path_factory, perm, alias, upper, values):
    """Round trip: a table written with its columns in any order, under any alias and case, reads back in the
    order asked for."""
    data = np.array(values).reshape(2, 4)
    names = [COLS[k][1 if alias[k] else 0] for k in range(4)]
    header = [names[k].upper() if upper else names[k] for k in perm]
    f = tmp_path_factory.mktemp("t") / "p.csv"
    f.write_text(",".join(header) + "\n" + "\n".join(",".join(repr(float(r[k])) for k in perm) for r in data) + "\n")
    t = read_table(f, COLS)
    assert t.has_header and t.names == ("x_mm", "y_mm", "z_mm", "theta_deg")
    np.testing.assert_array_equal(t.data, data)


def test_without_header_by_position(tmp_path):
    f = tmp_path / "p.csv"
    f.write_text("# a comment\n\n1,2,3,4\n5,6,7,8\n")
    t = read_table(f, COLS)
    assert not t.has_header and t.rows.tolist() == [3, 4]
    np.testing.assert_array_equal(t.column("z_mm"), [3, 7])


@pytest.mark.parametrize("text, words", [
    ("x,y,x,theta\n1,2,3,4\n", "row 1: column 'x' appears twice (columns 1 and 3)"),
    ("x,x_mm,y,z,theta\n1,1,2,3,4\n", "columns ['x', 'x_mm'] are the same column 'x_mm'"),
    ("x,y,theta\n1,2,4\n", "missing column(s) 'z_mm' (or 'z')"),
    ("x,y,z,theta,w\n1,2,3,4,5\n", "unknown column(s) ['w']"),
    ("x,y,z,theta\n1,2,3\n", "row 2: expected 4 values (x, y, z, theta), got 3"),
    ("x,y,z,theta\n1,2,,4\n", "row 2, column 'z': '' is not a number"),
    ("1,2,3,4\n1,2,inf,4\n", "row 2: NaN or infinite value 'inf' in column 'z_mm'"),
    ("x,,z,theta\n1,2,3,4\n", "row 1, column 2: empty column name"),
    ("# only a comment\n", "no data rows"),
])
def test_errors_name_file_row_and_column(tmp_path, text, words):
    f = tmp_path / "bad.csv"
    f.write_text(text)
    with pytest.raises(TableError) as info:
        read_table(f, COLS, what="input")
    assert words in str(info.value) and f"input {f}" in str(info.value)
    assert isinstance(info.value, OrigamiHapticsError) and isinstance(info.value, ValueError)


def test_extra_columns_can_be_ignored_and_header_required(tmp_path):
    f = tmp_path / "p.csv"
    f.write_text("t,x,y,z,theta,note\n0,1,2,3,4,5\n")
    assert read_table(f, COLS, extra="ignore").data.tolist() == [[1, 2, 3, 4]]
    g = tmp_path / "n.csv"
    g.write_text("1,2\n")
    with pytest.raises(TableError, match="needs a header row"):
        read_table(g, header="required")


def test_not_utf8_and_missing_files_are_named(tmp_path):
    f = tmp_path / "latin1.csv"
    f.write_bytes("x,y,z,θ\n".encode("utf-16"))
    with pytest.raises(TableError, match=f"{f} is not UTF-8 text"):
        read_table(f, COLS)
    with pytest.raises(TableError, match="cannot read .*nope.csv: No such file"):
        read_table(tmp_path / "nope.csv", COLS)


def test_the_tracker_reader_reads_columns_by_name(tmp_path):
    """haptics.recording.read_finger_samples goes through the shared reader: a header in another order is read by
    name (the old reader skipped the header and took the columns by position)."""
    from origami_haptics.haptics.recording import read_finger_samples

    f = tmp_path / "f.csv"
    f.write_text("time,qw,qx,qy,qz,z,y,x\n0,1,0,0,0,0.03,0.02,0.01\n0.01,1,0,0,0,0.03,0.02,0.01\n")
    a = read_finger_samples(f)
    np.testing.assert_allclose(a[0], [0, 0.01, 0.02, 0.03, 1, 0, 0, 0])
    f.write_text("t,x,y,z,qw,qx,qy,qz,extra\n0,0,0,0,1,0,0,0,1\n")
    with pytest.raises(ValueError, match=r"unknown column\(s\) \['extra'\]"):
        read_finger_samples(f)


def test_the_characterisation_reader_goes_through_the_shared_reader(tmp_path):
    from origami_haptics.experiments.characterisation import read_force_log

    f = tmp_path / "f.csv"
    f.write_text("Time,Fx,Fy,Fz,Tx,Ty,Tz,Fx\n0,1,0,0,0,0,0,0\n")
    with pytest.raises(ValueError, match="column 'fx' appears twice"):  # the old reader took the first one
        read_force_log(f)
