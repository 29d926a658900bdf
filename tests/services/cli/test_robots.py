"""tlgc reproduce: the start orientation it sends, the orientations it shows."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from schemas.base import Array
from schemas.reproduction import ReproduceReply, ReproduceRequest
from schemas.robot import JointTrajectory
from services.cli import robots
from services.cli.demo_files import load_demos
from services.cli.main import EXIT_USAGE, main

K = 12
POSITIONS = np.linspace((0.4, 0.0, 0.3), (0.6, 0.1, 0.2), K)
TIMES = np.linspace(0.0, 1.1, K)
# The tool tilts by 30 degrees about y along the path.
TURNS = Rotation.from_rotvec(np.outer(np.linspace(0, np.pi / 6, K), (0, 1, 0)))


def reply(orientations: np.ndarray | None) -> ReproduceReply:
    traj = JointTrajectory.from_arrays(
        ["j0"], [0.0, 1.1], np.zeros((2, 1)), np.zeros((2, 1)), np.zeros((2, 1))
    )
    return ReproduceReply(
        skill="pour",
        revision=1,
        robot="jaco",
        start=(0.4, 0.0, 0.3),
        cartesian_path=Array.from_numpy(POSITIONS),
        orientations=None if orientations is None else Array.from_numpy(orientations),
        path_times=Array.from_numpy(TIMES),
        trajectory=traj,
        duration=1.1,
        time_optimal_duration=1.0,
    )


@pytest.fixture
def sent(monkeypatch: pytest.MonkeyPatch) -> list[ReproduceRequest]:
    """The requests ``tlgc reproduce`` sends; it gets the pour's poses back."""
    requests: list[ReproduceRequest] = []

    def ask(args: Any, key: str, req: Any, reply_type: Any, long: bool = False) -> Any:
        requests.append(req)
        return reply(TURNS.as_quat() if req.skill == "pour" else None)

    monkeypatch.setattr(robots, "ask", ask)
    return requests


def test_the_start_orientation_travels_named(
    sent: list[ReproduceRequest], capsys: pytest.CaptureFixture[str]
) -> None:
    argv = [
        "reproduce",
        "pour",
        "--robot",
        "jaco",
        "--start-orientation",
        "0,0,0.6,0.8",
    ]
    assert main(argv) == 0
    (req,) = sent
    assert req.start_orientation is not None
    assert req.start_orientation.xyzw == (0.0, 0.0, 0.6, 0.8)
    out = capsys.readouterr().out
    assert "orientations (x, y, z, w): from (0.000, 0.000, 0.000, 1.000) to " in out
    assert "(0.000, 0.259, 0.000, 0.966), 30.0 deg apart" in out
    assert main(["reproduce", "reach", "--robot", "jaco"]) == 0
    assert sent[1].start_orientation is None
    assert "orientations" not in capsys.readouterr().out


def test_the_correspondence_is_the_skills_unless_asked(
    sent: list[ReproduceRequest],
) -> None:
    assert main(["reproduce", "reach", "--robot", "jaco"]) == 0
    argv = ["reproduce", "reach", "--robot", "jaco", "--correspondence", "polar"]
    assert main(argv) == 0
    assert [req.correspondence for req in sent] == [None, "polar"]


@pytest.mark.parametrize(
    ("value", "why"),
    [("0,0,1", "expected 4 numbers, got 3"), ("0,0,0.5,0.5", "norm 1, got 0.707")],
)
def test_a_bad_start_orientation_is_a_usage_error_and_nothing_is_sent(
    sent: list[ReproduceRequest],
    capsys: pytest.CaptureFixture[str],
    value: str,
    why: str,
) -> None:
    argv = ["reproduce", "pour", "--robot", "jaco", "--start-orientation", value]
    assert main(argv) == EXIT_USAGE
    err = capsys.readouterr().err
    assert "--start-orientation must be QX,QY,QZ,QW" in err
    assert why in err
    assert sent == []


def test_a_csv_output_is_a_demo_file_tlgc_learn_reads_back(
    sent: list[ReproduceRequest], tmp_path: Path
) -> None:
    folder = tmp_path / "demos"
    folder.mkdir()
    argv = ["reproduce", "pour", "--robot", "jaco", "-o", str(folder / "0.csv")]
    assert main(argv) == 0
    assert (folder / "0.csv").read_text().splitlines()[0] == "t,x,y,z,qx,qy,qz,qw"
    back = load_demos(folder)
    np.testing.assert_allclose(back.demos[0], POSITIONS, rtol=1e-15)
    assert back.times is not None
    np.testing.assert_allclose(back.times[0], TIMES, rtol=1e-15)
    assert back.orientations is not None
    np.testing.assert_allclose(back.orientations[0], TURNS.as_quat(), rtol=1e-15)


def test_an_npz_output_has_orientations_only_for_a_skill_with_them(
    sent: list[ReproduceRequest], tmp_path: Path
) -> None:
    for skill in ("pour", "reach"):
        path = tmp_path / f"{skill}.npz"
        assert main(["reproduce", skill, "--robot", "jaco", "-o", str(path)]) == 0
        with np.load(path) as data:
            np.testing.assert_array_equal(data["positions"], POSITIONS)
            np.testing.assert_array_equal(data["times"], TIMES)
            if skill == "pour":
                np.testing.assert_array_equal(data["orientations"], TURNS.as_quat())
            else:
                assert "orientations" not in data
