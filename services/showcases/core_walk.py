"""The core walkthrough: learn a skill, reproduce it, draw it (no system)."""

from __future__ import annotations

import logging
import time
from pathlib import Path

import numpy as np

import tlgc
from services.scene.figures import plot_skill

log = logging.getLogger("tlgc.demo")


def run_core(out_dir: str | Path = "out") -> Path:
    """Learn a skill from synthetic demonstrations, reproduce it, and plot it.

    Parameters
    ----------
    out_dir : str or Path
        Folder for ``skill.npz`` and ``skill.png``.

    Returns
    -------
    Path
        The PNG written.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(2018)
    demos = tlgc.data.synthetic_demos(
        "reach", n_demos=5, n_points=400, rng=rng, vary_length=True
    )
    lengths = ", ".join(str(len(d)) for d in demos)
    log.info("5 synthetic reaching demonstrations of %s samples", lengths)
    t0 = time.perf_counter()
    model = tlgc.encode(demos, cross_section="spline", n_points=400)
    t1 = time.perf_counter()
    log.info(
        "encoded a %s cylinder of %d sections, directrix %.3f m long, in %.1f ms",
        model.cross_section,
        model.n_points,
        model.length,
        1e3 * (t1 - t0),
    )
    starts = tlgc.sample_starts(model, 6, rng)
    fixed = tlgc.reproduce(model, starts)
    convergent = tlgc.reproduce(model, starts[:2], strategy="convergent")
    t2 = time.perf_counter()
    inside = tlgc.contains(model, np.concatenate((fixed, convergent)).reshape(-1, 3))
    log.info(
        "8 reproductions (6 fixed, 2 convergent) in %.1f ms; %d of %d points inside",
        1e3 * (t2 - t1),
        int(inside.sum()),
        inside.size,
    )
    tlgc.save(model, out / "skill.npz")
    png = plot_skill(
        model,
        out / "skill.png",
        reproductions=[*fixed, *convergent],
        labels=["fixed"] * len(fixed) + ["convergent"] * len(convergent),
        title="TLGC: a reaching skill from 5 demonstrations",
    )
    log.info("wrote %s and %s", out / "skill.npz", png)
    return png
