"""The tool axes ``tlgc plot`` draws along a skill with orientation (Agg, headless)."""

from __future__ import annotations

import argparse
import hashlib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pytest
from mpl_toolkits.mplot3d.art3d import Line3DCollection
from scipy.spatial.transform import Rotation

import tlgc
from schemas.skills import EncodeOptions, ModelReply, SkillInfo
from services.cli import recordings
from services.scene.figures import REPRODUCTION_POSES, plot_skill, skill_figure
from services.scene.geometry import MAX_POSES, mean_orientations, pose_samples


@pytest.fixture(scope="module")
def posed() -> tlgc.GeneralizedCylinder:
    positions, orientations = tlgc.data.synthetic_poses(
        "pour", n_demos=4, n_points=80, rng=np.random.default_rng(11)
    )
    return tlgc.encode(positions, orientations=orientations)


@pytest.fixture(autouse=True)
def _close_figures() -> Iterator[None]:
    yield
    plt.close("all")


def _axes_collections(fig: Any) -> dict[str, list[Line3DCollection]]:
    """The figure's tool-axis line collections by gid (``tool-x``, ...)."""
    (ax,) = fig.axes
    out: dict[str, list[Line3DCollection]] = {}
    for artist in ax.collections:
        gid = artist.get_gid()
        if isinstance(artist, Line3DCollection) and gid and gid.startswith("tool-"):
            out.setdefault(gid, []).append(artist)
    return out


def _directions(collection: Line3DCollection) -> np.ndarray:
    segments = np.asarray(collection._segments3d)  # (m, 2, 3), world [m]
    steps = segments[:, 1] - segments[:, 0]
    return np.asarray(steps / np.linalg.norm(steps, axis=1, keepdims=True))


def test_the_tool_axes_are_drawn_along_the_directrix_and_each_reproduction(
    posed: tlgc.GeneralizedCylinder,
) -> None:
    starts = tlgc.sample_starts(posed, 3, np.random.default_rng(0))
    poses = tlgc.reproduce(posed, starts)
    assert isinstance(poses, tlgc.Poses)
    fig = skill_figure(
        posed,
        reproductions=list(poses.positions),
        orientations=list(poses.orientations),
    )
    axes = _axes_collections(fig)
    assert sorted(axes) == ["tool-x", "tool-y", "tool-z"]
    assert all(len(c) == 1 + 3 for c in axes.values())  # the mean, 3 reproductions
    mean = mean_orientations(posed)
    assert mean is not None
    at = pose_samples(posed.n_points)
    frames = Rotation.from_quat(mean[at]).as_matrix()
    for i, name in enumerate("xyz"):
        along_mean, *along_reproductions = axes[f"tool-{name}"]
        assert along_mean.get_label() == f"tool {name} axis"
        np.testing.assert_allclose(_directions(along_mean), frames[:, :, i], atol=1e-12)
        tails = np.asarray(along_mean._segments3d)[:, 0]
        np.testing.assert_allclose(tails, posed.directrix[at], atol=1e-12)
        for collection, turns in zip(
            along_reproductions, poses.orientations, strict=True
        ):
            keep = pose_samples(posed.n_points, REPRODUCTION_POSES)
            tool = Rotation.from_quat(turns[keep]).as_matrix()[:, :, i]
            np.testing.assert_allclose(_directions(collection), tool, atol=1e-12)
    assert len(np.asarray(axes["tool-x"][0]._segments3d)) == MAX_POSES
    labels = fig.axes[0].get_legend_handles_labels()[1]
    assert {"tool x axis", "tool y axis", "tool z axis"} <= set(labels)


def test_a_skill_without_orientation_has_no_tool_axes() -> None:
    demos = tlgc.data.synthetic_demos(
        "reach", n_demos=3, n_points=60, rng=np.random.default_rng(2)
    )
    model = tlgc.encode(demos)
    starts = tlgc.sample_starts(model, 2, np.random.default_rng(0))
    fig = skill_figure(model, reproductions=list(tlgc.reproduce(model, starts)))
    assert _axes_collections(fig) == {}


def test_labelled_reproductions_each_have_a_colour_and_a_legend_entry() -> None:
    demos = tlgc.data.synthetic_demos(
        "reach", n_demos=3, n_points=60, rng=np.random.default_rng(2)
    )
    model = tlgc.encode(demos)
    paths = list(tlgc.reproduce(model, tlgc.sample_starts(model, 3, 0)))
    names = ["reproduction", "correction", "refined"]
    fig = skill_figure(model, reproductions=paths, labels=names)
    (ax,) = fig.axes
    handles, texts = ax.get_legend_handles_labels()
    drawn = dict(zip(texts, handles, strict=True))
    assert set(names) <= set(drawn)
    assert len({drawn[name].get_color() for name in names}) == 3
    for name, path in zip(names, paths, strict=True):
        np.testing.assert_array_equal(np.asarray(drawn[name].get_data_3d()).T, path)
    # Unlabelled: one red legend entry for all of them; a repeated label: one
    # entry, one colour.
    plain = skill_figure(model, reproductions=paths)
    texts = plain.axes[0].get_legend_handles_labels()[1]
    assert texts.count("reproductions") == 1
    grouped = skill_figure(
        model, reproductions=paths, labels=["fixed", "fixed", "convergent"]
    )
    lines = [line for line in grouped.axes[0].lines if len(line.get_xdata()) > 1]
    colours = [line.get_color() for line in lines[-3:]]
    assert colours[0] == colours[1] != colours[2]
    texts = grouped.axes[0].get_legend_handles_labels()[1]
    assert texts.count("fixed") == texts.count("convergent") == 1
    with pytest.raises(ValueError, match="labels must be one per reproduction"):
        skill_figure(model, reproductions=paths, labels=names[:2])


def test_orientations_must_be_one_per_reproduction(
    posed: tlgc.GeneralizedCylinder,
) -> None:
    poses = tlgc.reproduce(posed, posed.directrix[0])
    assert isinstance(poses, tlgc.Poses)
    with pytest.raises(ValueError, match="one per reproduction"):
        skill_figure(
            posed,
            reproductions=[poses.positions, poses.positions],
            orientations=[poses.orientations],
        )


def test_tlgc_plot_draws_a_posed_skill_with_its_reproductions_axes(
    posed: tlgc.GeneralizedCylinder,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    blob = tlgc.model_to_bytes(posed)
    info = SkillInfo(
        name="pour",
        revision=1,
        kind="learned",
        created_ns=1,
        n_demos=posed.n_demos,
        n_points=posed.n_points,
        has_orientation=True,
        options=EncodeOptions(),
        model_sha256=hashlib.sha256(blob).hexdigest(),
        model_size=len(blob),
    )
    monkeypatch.setattr(
        recordings, "ask", lambda *_a, **_k: ModelReply(info=info, model=blob)
    )
    drawn: dict[str, Any] = {}

    def spy(model: tlgc.GeneralizedCylinder, path: Path, **kwargs: Any) -> Path:
        drawn.update(kwargs)
        return plot_skill(model, path, **kwargs)

    monkeypatch.setattr("services.scene.figures.plot_skill", spy)
    out = tmp_path / "pour.png"
    args = argparse.Namespace(
        name="pour", revision=None, output=out, reproductions=3, seed=0, title=""
    )
    assert recordings.plot(args) == 0
    assert out.stat().st_size > 10_000
    assert [r.shape for r in drawn["reproductions"]] == [(posed.n_points, 3)] * 3
    assert [q.shape for q in drawn["orientations"]] == [(posed.n_points, 4)] * 3
