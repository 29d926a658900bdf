from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from services.cli.demo_files import DemoFileError, load_demos
from services.cli.main import EXIT_USAGE, main

RNG = np.random.default_rng(5)
DEMOS = RNG.normal(size=(3, 20, 3))


def test_npz_with_demos_and_times(tmp_path: Path) -> None:
    times = np.tile(np.linspace(0, 1, 20), (3, 1))
    np.savez(tmp_path / "d.npz", demos=DEMOS, times=times)
    demos, got_times, turns = load_demos(tmp_path / "d.npz")
    assert turns is None
    np.testing.assert_array_equal(np.stack(demos), DEMOS)
    assert got_times is not None
    np.testing.assert_array_equal(np.stack(got_times), times)


def test_npz_without_demos_names_what_it_has(tmp_path: Path) -> None:
    np.savez(tmp_path / "d.npz", trajectories=DEMOS)
    with pytest.raises(
        DemoFileError, match=r"no array 'demos' \(has \['trajectories'\]\)"
    ):
        load_demos(tmp_path / "d.npz")


def test_npz_with_the_wrong_shape(tmp_path: Path) -> None:
    np.savez(tmp_path / "d.npz", demos=DEMOS[:, :, :2])
    with pytest.raises(DemoFileError, match=r"\(n_demos, n, 3\), got \(3, 20, 2\)"):
        load_demos(tmp_path / "d.npz")


def test_json_with_demos_of_different_lengths(tmp_path: Path) -> None:
    doc = {"demos": [DEMOS[0].tolist(), DEMOS[1, :12].tolist()]}
    (tmp_path / "d.json").write_text(json.dumps(doc))
    demos, times, _ = load_demos(tmp_path / "d.json")
    assert [d.shape for d in demos] == [(20, 3), (12, 3)]
    assert times is None
    (tmp_path / "bare.json").write_text(json.dumps([DEMOS[0].tolist()]))
    assert len(load_demos(tmp_path / "bare.json")[0]) == 1


def test_csv_folder_with_header_and_time_column(tmp_path: Path) -> None:
    for i, demo in enumerate(DEMOS):
        t = np.linspace(0, 2, len(demo))[:, None]
        np.savetxt(
            tmp_path / f"demo_{i}.csv",
            np.hstack([t, demo]),
            delimiter=",",
            header="t,x,y,z",
            comments="",
        )
    demos, times, _ = load_demos(tmp_path)
    np.testing.assert_allclose(np.stack(demos), DEMOS, rtol=1e-15)
    assert times is not None
    np.testing.assert_allclose(times[2], np.linspace(0, 2, 20))


def test_csv_folder_of_xyz_files_is_read_in_name_order(tmp_path: Path) -> None:
    for i, demo in enumerate(DEMOS):
        np.savetxt(tmp_path / f"{'cba'[i]}.csv", demo, delimiter=",")
    demos, times, _ = load_demos(tmp_path)
    np.testing.assert_allclose(demos[0], DEMOS[2])
    assert times is None


def test_missing_and_unknown_inputs_are_named(tmp_path: Path) -> None:
    with pytest.raises(DemoFileError, match="no such file"):
        load_demos(tmp_path / "nope.npz")
    (tmp_path / "d.txt").write_text("1,2,3")
    with pytest.raises(DemoFileError, match=r"expected a \.npz or \.json"):
        load_demos(tmp_path / "d.txt")
    (tmp_path / "empty").mkdir()
    with pytest.raises(DemoFileError, match=r"no \.csv files"):
        load_demos(tmp_path / "empty")


def test_a_model_file_is_refused_as_a_model(tmp_path: Path) -> None:
    import tlgc

    model = tlgc.encode(list(DEMOS))
    tlgc.save(model, tmp_path / "m.npz")
    with pytest.raises(DemoFileError, match=r"m\.npz: this is a tlgc model file"):
        load_demos(tmp_path / "m.npz")


DEEP = 100_000


@pytest.mark.parametrize(
    "text",
    [
        "[" * DEEP + "]" * DEEP,
        '{"demos": ' + "[" * DEEP + "]" * DEEP + "}",
        '{"demos": [[[0, 0, 0]]], "times": ' + "[" * DEEP + "]" * DEEP + "}",
        '{"a": ' * DEEP + "1" + "}" * DEEP,
    ],
    ids=["bare", "demos", "times", "keys"],
)
def test_json_nested_too_deep_is_a_demo_file_error(tmp_path: Path, text: str) -> None:
    path = tmp_path / "deep.json"
    path.write_text(text)
    with pytest.raises(DemoFileError, match=r"deep\.json: "):
        load_demos(path)


@pytest.mark.parametrize(
    ("doc", "match"),
    [
        ({"demos": [[[0, 0, 0], [1, 1]]]}, r"demos\[0\] must be a list of \[x, y, z\]"),
        ({"demos": [[["a", "b", "c"]]]}, r"demos\[0\] must be .*numbers only"),
        ({"demos": [[[True, False, True]]]}, r"demos\[0\] must be .*numbers only"),
        ({"demos": [[[0, 0, 0]]], "times": 3}, "'times' must be a list"),
        ({"demos": [[[0, 0, 0]]], "times": [[0, "x"]]}, r"times\[0\] must be"),
    ],
)
def test_json_that_is_not_numbers_is_a_demo_file_error(
    tmp_path: Path, doc: object, match: str
) -> None:
    path = tmp_path / "d.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(DemoFileError, match=match):
        load_demos(path)


def test_tlgc_learn_of_a_deep_json_exits_2_with_a_message(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "deep.json"
    path.write_text("[" * DEEP + "]" * DEEP)
    assert main(["learn", "x", str(path)]) == EXIT_USAGE == 2
    assert (
        "deep.json: cannot read it as JSON (nested too deeply"
        in capsys.readouterr().err
    )
