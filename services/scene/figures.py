"""Figures of a skill like the paper's: cylinder, demos, directrix, reproductions.

A skill with orientation also shows the tool's axes (x red, y green, z blue)
along its directrix (the mean orientation) and along each reproduction given
with orientations (unit quaternions, scalar-last ``(x, y, z, w)``).

Headless (matplotlib's Agg backend); nothing here is numerics: the geometry comes
from :mod:`tlgc` and :mod:`services.scene.geometry`.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, Final

import numpy as np
import numpy.typing as npt

import tlgc
from services.scene.geometry import (
    AXIS_COLORS,
    axis_segments,
    mean_orientations,
)

if TYPE_CHECKING:
    from matplotlib.figure import Figure

FloatArray = npt.NDArray[np.float64]


AXIS_FRACTION: Final = 0.08  # a drawn tool axis, of the figure's extent


REPRODUCTION_POSES: Final = 8  # tool axes along each reproduction (fewer: many)

# Colour, line style, width and opacity of labelled reproductions, in turn
# (unlabelled: red). The second is a wide band, so that a path drawn along it
# (a refined skill along its correction) shows on it.
LABELLED_STYLES: Final = (
    ("tab:red", "-", 1.4, 1.0),
    ("tab:green", "-", 5.0, 0.45),
    ("tab:purple", "--", 1.6, 1.0),
    ("tab:brown", "-.", 1.6, 1.0),
)


def plot_skill(
    model: tlgc.GeneralizedCylinder,
    path: str | Path,
    *,
    reproductions: Sequence[FloatArray] | FloatArray = (),
    orientations: Sequence[FloatArray] | FloatArray = (),
    title: str = "",
    obstacles: Sequence[tuple[FloatArray, float]] = (),
    labels: Sequence[str] = (),
) -> Path:
    """Draw ``model`` with its demonstrations and ``reproductions`` to a PNG file.

    Parameters are those of :func:`skill_figure`, and ``path``, the output
    file (PNG).

    Returns
    -------
    Path
        The file written.
    """
    import matplotlib.pyplot as plt

    fig = skill_figure(
        model,
        reproductions=reproductions,
        orientations=orientations,
        title=title,
        obstacles=obstacles,
        labels=labels,
    )
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)
    return out


def skill_figure(
    model: tlgc.GeneralizedCylinder,
    *,
    reproductions: Sequence[FloatArray] | FloatArray = (),
    orientations: Sequence[FloatArray] | FloatArray = (),
    title: str = "",
    obstacles: Sequence[tuple[FloatArray, float]] = (),
    labels: Sequence[str] = (),
) -> Figure:
    """Return the figure of ``model`` with its demonstrations and ``reproductions``.

    Parameters
    ----------
    model : GeneralizedCylinder
        With orientations, its mean tool axes are drawn along the directrix.
    reproductions : sequence of array (n_points, 3)
        Trajectories to draw in red.
    orientations : sequence of array (n_points, 4)
        The tool's orientation along each reproduction (``world_R_tool``, unit,
        ``x, y, z, w``): its axes are drawn too. Empty: none.
    title : str
        Figure title.
    obstacles : sequence of (center (3,), radius)
        Spheres to draw, [m].
    labels : sequence of str
        The label of each reproduction: each distinct label gets its own
        colour and line style (:data:`LABELLED_STYLES`, in turn) and one legend
        entry. Empty: all red, one entry.

    Returns
    -------
    matplotlib.figure.Figure
        Not shown; close it with ``matplotlib.pyplot.close``.

    Raises
    ------
    ValueError
        If ``orientations`` or ``labels`` are given but not one per reproduction.
    """
    for name, given in (("orientations", orientations), ("labels", labels)):
        if len(given) and len(given) != len(reproductions):
            raise ValueError(
                f"{name} must be one per reproduction ({len(reproductions)}), "
                f"got {len(given)}"
            )
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(8, 7), dpi=110)
    ax = fig.add_subplot(projection="3d")
    rings = tlgc.surface_points(model)
    step = max(1, len(rings) // 60)
    ax.plot_surface(
        rings[::step, :, 0],
        rings[::step, :, 1],
        rings[::step, :, 2],
        color="tab:blue",
        alpha=0.12,
        linewidth=0,
        shade=False,
    )
    for ring in rings[:: max(1, len(rings) // 25)]:
        ax.plot(*ring.T, color="tab:blue", alpha=0.35, linewidth=0.6)
    for k, demo in enumerate(model.trimmed_demos):
        ax.plot(
            *demo.T,
            color="0.35",
            linewidth=1.0,
            label="demonstrations" if k == 0 else None,
        )
    ax.plot(*model.directrix.T, "k--", linewidth=1.2, label="directrix")
    names = list(labels) if len(labels) else ["reproductions"] * len(reproductions)
    # A style per distinct label, in order; its legend entry on its first path.
    styles = {
        name: LABELLED_STYLES[i % len(LABELLED_STYLES)]
        for i, name in enumerate(dict.fromkeys(names))
    }
    shown: set[str] = set()
    for rep, name in zip(reproductions, names, strict=True):
        color, style, width, alpha = styles[name]
        label = None if name in shown else name
        shown.add(name)
        ax.plot(
            *np.asarray(rep).T,
            color=color,
            linestyle=style,
            linewidth=width,
            alpha=alpha,
            label=label,
        )
        ax.scatter(*np.asarray(rep)[0], color=color, s=12)
    u, v = np.mgrid[0 : 2 * np.pi : 24j, 0 : np.pi : 12j]
    for center, radius in obstacles:
        ax.plot_surface(
            center[0] + radius * np.cos(u) * np.sin(v),
            center[1] + radius * np.sin(u) * np.sin(v),
            center[2] + radius * np.cos(v),
            color="tab:orange",
            alpha=0.5,
        )
    lo, hi = rings.reshape(-1, 3).min(axis=0), rings.reshape(-1, 3).max(axis=0)
    centre, half = (lo + hi) / 2, float((hi - lo).max()) / 2
    length = AXIS_FRACTION * 2.0 * half
    mean = mean_orientations(model)
    if mean is not None:
        _draw_axes(ax, axis_segments(model.directrix, mean, length), 1.6, labels=True)
    for rep, turns in zip(reproductions, orientations, strict=False):  # may be none
        segments = axis_segments(
            np.asarray(rep), np.asarray(turns), 0.6 * length, REPRODUCTION_POSES
        )
        _draw_axes(ax, segments, 0.9)
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title(
        title or f"{model.cross_section} cross-sections, {model.n_demos} demonstrations"
    )
    ax.legend(loc="upper left")
    return fig


def _draw_axes(
    ax: Any, segments: FloatArray, width: float, labels: bool = False
) -> None:
    """Add one line collection per tool axis, (3, m, 2, 3) segments [m]."""
    from mpl_toolkits.mplot3d.art3d import Line3DCollection

    for i, (name, rgb) in enumerate(zip("xyz", AXIS_COLORS, strict=True)):
        ax.add_collection3d(
            Line3DCollection(
                list(segments[i]),
                colors=[rgb],
                linewidths=width,
                label=f"tool {name} axis" if labels else None,
                gid=f"tool-{name}",
            )
        )
