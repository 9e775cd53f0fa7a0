"""ComTrajectory validation and the CSV reader/writer."""

import re

import numpy as np
import pytest

from comtraj import ComTrajectory, TrajectoryError, read_csv, write_csv


def _traj(n=50, **kw):
    t = np.linspace(0, 2, n)
    y = 0.5 + 0.45 * (t / 2)
    x = 0.1 * np.sin(np.pi * t / 2)
    return ComTrajectory(t, x, y, **kw)


def test_valid_trajectory_is_frozen_float64():
    tr = _traj(subject="s1", trial=2, source="mem")
    assert tr.time.dtype == np.float64 and len(tr) == 50
    assert tr.rise == pytest.approx(0.45) and tr.duration == pytest.approx(2.0)
    with pytest.raises(ValueError):
        tr.time[0] = 1.0
    with pytest.raises(AttributeError):
        tr.subject = "x"


def _put(a, i, v):
    a = a.copy()
    a[i] = v
    return a


@pytest.mark.parametrize(
    "mutate,pattern",
    [
        (lambda t, x, y: (t, x[:-1], y), r"mismatched lengths"),
        (lambda t, x, y: (t, _put(x, 7, np.nan), y), r"sample 7.*com_x.*non-finite"),
        (lambda t, x, y: (t, x, _put(y, 3, np.inf)), r"sample 3.*com_y.*non-finite"),
        (lambda t, x, y: (t[:5], x[:5], y[:5]), r"too few samples: 5"),
        (lambda t, x, y: (_put(t, 9, t[8]), x, y), r"sample 9.*time not strictly increasing"),
        (lambda t, x, y: (t, x, y[::-1]), r"trajectory never rises"),
    ],
)
def test_invalid_trajectories(mutate, pattern):
    tr = _traj()
    t, x, y = mutate(tr.time.copy(), tr.com_x.copy(), tr.com_y.copy())
    with pytest.raises(TrajectoryError, match=r"^src\.csv: " + pattern) as ei:
        ComTrajectory(t, x, y, source="src.csv")
    assert "\n" not in str(ei.value)


def test_csv_round_trip(tmp_path):
    trs = [_traj(subject="alice", trial=1), _traj(40, subject="alice", trial=2)]
    p = write_csv(tmp_path / "alice.csv", trs)
    back = read_csv(p)
    assert [(b.subject, b.trial, len(b)) for b in back] == [("alice", 1, 50), ("alice", 2, 40)]
    for a, b in zip(trs, back, strict=True):
        np.testing.assert_array_equal(a.time, b.time)
        np.testing.assert_array_equal(a.com_x, b.com_x)
        np.testing.assert_array_equal(a.com_y, b.com_y)
        assert b.source == str(p)


def test_csv_units_sign_stem_and_extra_columns(tmp_path):
    p = tmp_path / "bob.csv"
    rows = ["Time, COM_X ,com_y,marker"] + [
        f"{i * 0.01},{-100 * np.sin(i / 20)},{500 + 20 * i},zzz" for i in range(30)
    ]
    p.write_text("\n".join(rows) + "\n\n")
    (tr,) = read_csv(p, units="mm", forward_sign=-1)
    assert tr.subject == "bob" and tr.trial == 1
    assert tr.com_y[0] == pytest.approx(0.5) and tr.com_x[10] == pytest.approx(0.1 * np.sin(0.5))


def test_csv_several_subjects_and_trials(tmp_path):
    p = tmp_path / "all.csv"
    lines = ["subject,trial,time,com_x,com_y"]
    for subj in ("s1", "s2"):
        for trial in ("a", "b"):
            lines += [f"{subj},{trial},{i * 0.1},0.0,{0.5 + 0.02 * i}" for i in range(12)]
    p.write_text("\n".join(lines))
    got = [(t.subject, t.trial) for t in read_csv(p)]
    assert got == [("s1", "a"), ("s1", "b"), ("s2", "a"), ("s2", "b")]


GOOD_ROWS = [f"{i * 0.01},{0.05 * np.sin(i / 10)},{0.5 + 0.01 * i}" for i in range(30)]


def _rows_with(i, text):
    rows = list(GOOD_ROWS)
    rows[i] = text
    return rows


BAD_CSVS = {
    "empty": ("", r"empty file"),
    "header_only": ("time,com_x,com_y\n", r"empty file"),
    "missing_column": ("time,com_x,height\n" + "\n".join(GOOD_ROWS),
                       r"row 1: missing column 'com_y'"),
    "non_numeric": ("time,com_x,com_y\n" + "\n".join(_rows_with(4, "0.04,abc,0.54")),
                    r"row 6: column com_x: non-numeric value 'abc'"),
    "nan": ("time,com_x,com_y\n" + "\n".join(_rows_with(9, "0.09,0.01,nan")),
            r"row 11: column com_y: non-finite"),
    "inf": ("time,com_x,com_y\n" + "\n".join(_rows_with(2, "0.02,inf,0.52")),
            r"row 4: column com_x: non-finite"),
    "too_few": ("time,com_x,com_y\n" + "\n".join(GOOD_ROWS[:4]), r"too few samples: 4"),
    "time_not_increasing": ("time,com_x,com_y\n" + "\n".join(_rows_with(12, "0.05,0.01,0.62")),
                            r"row 14: time not strictly increasing"),
    "never_rises": ("time,com_x,com_y\n"
                    + "\n".join(f"{i * 0.01},0.0,{0.9 - 0.01 * i}" for i in range(30)),
                    r"never rises"),
}


@pytest.mark.parametrize("case", sorted(BAD_CSVS))
def test_bad_csv_names_file_row_and_problem(tmp_path, case):
    text, pattern = BAD_CSVS[case]
    p = tmp_path / f"{case}.csv"
    p.write_text(text)
    with pytest.raises(TrajectoryError) as ei:
        read_csv(p)
    msg = str(ei.value)
    assert msg.startswith(str(p) + ": ")
    assert re.search(pattern, msg), msg
    assert "\n" not in msg


def test_missing_file_is_trajectory_error(tmp_path):
    with pytest.raises(TrajectoryError, match="cannot open"):
        read_csv(tmp_path / "nope.csv")
