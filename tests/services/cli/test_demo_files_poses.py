"""Demonstration files with the tool's orientation: quaternions qx, qy, qz, qw."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from services.cli.demo_files import DemoFileError, load_demos
from services.cli.main import EXIT_USAGE, main

RNG = np.random.default_rng(6)
DEMOS = RNG.normal(size=(3, 20, 3))
TURNS = Rotation.random(60, random_state=RNG).as_quat().reshape(3, 20, 4)


def test_npz_with_orientations(tmp_path: Path) -> None:
    np.savez(tmp_path / "d.npz", demos=DEMOS, orientations=TURNS)
    got = load_demos(tmp_path / "d.npz")
    assert got.orientations is not None
    np.testing.assert_array_equal(np.stack(got.orientations), TURNS)
    assert got.times is None
    np.savez(tmp_path / "bad.npz", demos=DEMOS, orientations=TURNS[:, :, :3])
    with pytest.raises(
        DemoFileError,
        match=r"'orientations' must have shape \(3, 20, 4\).*\(3, 20, 3\)",
    ):
        load_demos(tmp_path / "bad.npz")


def test_json_with_orientations_of_demos_of_different_lengths(tmp_path: Path) -> None:
    doc = {
        "demos": [DEMOS[0].tolist(), DEMOS[1, :12].tolist()],
        "orientations": [TURNS[0].tolist(), TURNS[1, :12].tolist()],
    }
    (tmp_path / "d.json").write_text(json.dumps(doc))
    got = load_demos(tmp_path / "d.json")
    assert got.orientations is not None
    assert [q.shape for q in got.orientations] == [(20, 4), (12, 4)]
    np.testing.assert_array_equal(got.orientations[1], TURNS[1, :12])


@pytest.mark.parametrize(
    ("orientations", "match"),
    [
        ([TURNS[0].tolist()], r"'orientations' has 1 entries, 'demos' 2"),
        (
            [TURNS[0].tolist(), TURNS[1, :5].tolist()],
            r"orientations\[1\] has 5 quaternions, demos\[1\] 20 points",
        ),
        (
            [TURNS[0].tolist(), TURNS[1, :, :3].tolist()],
            r"orientations\[1\] must be a list of \[qx, qy, qz, qw\], got \(20, 3\)",
        ),
        ([TURNS[0].tolist(), "up"], r"orientations\[1\] must be .*numbers only"),
        (3, r"'orientations' must be a list of lists"),
    ],
    ids=["entries", "count", "width", "text", "not a list"],
)
def test_json_orientations_that_do_not_fit_are_named(
    tmp_path: Path, orientations: object, match: str
) -> None:
    doc = {
        "demos": [DEMOS[0].tolist(), DEMOS[1].tolist()],
        "orientations": orientations,
    }
    (tmp_path / "d.json").write_text(json.dumps(doc))
    with pytest.raises(DemoFileError, match=match):
        load_demos(tmp_path / "d.json")


def write_csv(path: Path, table: np.ndarray, header: str | None) -> None:
    np.savetxt(path, table, delimiter=",", header=header or "", comments="")


def test_csv_columns_are_read_by_their_header_names(tmp_path: Path) -> None:
    # Scalar first in the file: the names, not the positions, say which is w.
    for i in range(3):
        x, y, z = DEMOS[i].T
        qx, qy, qz, qw = TURNS[i].T
        t = np.linspace(0, 1, 20)
        table = np.column_stack([qw, qx, qy, qz, t, x, y, z])
        write_csv(tmp_path / f"{i}.csv", table, "qw,qx,qy,qz,t,x,y,z")
    got = load_demos(tmp_path)
    np.testing.assert_allclose(np.stack(got.demos), DEMOS, rtol=1e-15)
    assert got.orientations is not None
    np.testing.assert_allclose(np.stack(got.orientations), TURNS, rtol=1e-15)
    assert got.times is not None
    np.testing.assert_allclose(got.times[0], np.linspace(0, 1, 20))


def test_csv_without_header_takes_the_documented_order(tmp_path: Path) -> None:
    for i in range(3):
        t = np.linspace(0, 2, 20)[:, None]
        write_csv(tmp_path / f"{i}.csv", np.hstack([t, DEMOS[i], TURNS[i]]), None)
    got = load_demos(tmp_path / "")
    assert got.orientations is not None
    np.testing.assert_allclose(got.orientations[2], TURNS[2], rtol=1e-15)
    np.testing.assert_allclose(got.demos[2], DEMOS[2], rtol=1e-15)
    for f in tmp_path.glob("*.csv"):
        f.unlink()
    for i in range(3):
        write_csv(tmp_path / f"{i}.csv", np.hstack([DEMOS[i], TURNS[i]]), None)
    got = load_demos(tmp_path)
    assert got.times is None
    assert got.orientations is not None
    np.testing.assert_allclose(got.orientations[0], TURNS[0], rtol=1e-15)


@pytest.mark.parametrize(
    ("header", "columns", "match"),
    [
        ("a,b,c,d,e,f,g", 7, r"got 7 under the header 'a,b,c,d,e,f,g'"),
        ("x,y,z,qx,qy,qz", 6, r"missing qw"),
        ("x,y,qx,qy,qz,qw", 6, r"missing z"),
        ("x,y,z,x", 4, r"x,y,z once each"),
        (None, 5, r"optionally followed by qx,qy,qz,qw.*got 5"),
    ],
    ids=["unknown names", "no qw", "no z", "twice", "five"],
)
def test_csv_columns_that_leave_a_guess_are_refused(
    tmp_path: Path, header: str | None, columns: int, match: str
) -> None:
    write_csv(tmp_path / "0.csv", RNG.normal(size=(5, columns)), header)
    with pytest.raises(DemoFileError, match=match):
        load_demos(tmp_path)


def test_csv_files_with_and_without_quaternions_are_refused(tmp_path: Path) -> None:
    write_csv(tmp_path / "0.csv", np.hstack([DEMOS[0], TURNS[0]]), None)
    write_csv(tmp_path / "1.csv", DEMOS[1], None)
    with pytest.raises(DemoFileError, match="some files have quaternion columns"):
        load_demos(tmp_path)


def test_tlgc_learn_of_a_non_unit_orientation_exits_2_naming_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    turns = TURNS.copy()
    turns[1, 4] *= 1.5
    np.savez(tmp_path / "d.npz", demos=DEMOS, orientations=turns)
    assert main(["learn", "pour", str(tmp_path / "d.npz")]) == EXIT_USAGE
    err = capsys.readouterr().err
    assert "orientations.1: " in err
    assert "quaternion 4 (x, y, z, w) must have norm 1, got 1.5" in err
