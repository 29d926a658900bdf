"""The demonstration sets of the comparison and their start points.

Real: the paper's five sets (``tlgc.data.load_paper_dataset``), trimmed by their
``idx``. Synthetic: ``tlgc.data.synthetic_demos`` reach, arc and helix (5 demos)
and the paper's Fig. 11 case, two straight parallel demonstrations whose
demonstration space does not narrow at the end (``lines``, 2 demos).
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

import tlgc

FloatArray = npt.NDArray[np.float64]

N_STARTS = 10
SYNTHETIC_POINTS = 300
#: (name, kind, n_demos, seed); "fig11_lines" is the paper's Fig. 11 case.
SYNTHETIC = (
    ("fig11_lines", "lines", 2, 11),
    ("reach", "reach", 5, 1),
    ("arc", "arc", 5, 2),
    ("helix", "helix", 5, 3),
)
#: The paper's settings (components / basis functions) of §5.3: 2, 4, 8 on the
#: synthetic Fig. 11 case, 5, 10 on the real data of Fig. 12.
SYNTHETIC_SETTINGS = (2, 4, 8)
REAL_SETTINGS = (5, 10)


@dataclass(frozen=True)
class DemoSet:
    """One set of demonstrations.

    Attributes
    ----------
    name : str
    kind : {"real", "synthetic"}
    raw : array, shape (n, N, 3)
        Untrimmed demonstrations (what ``tlgc.encode`` takes with ``trim``).
    trim : (int, int)
        Samples dropped at the start and at the end.
    settings : tuple of int
        Components / basis functions of the baselines on this set.
    units : str
    """

    name: str
    kind: str
    raw: FloatArray
    trim: tuple[int, int]
    settings: tuple[int, ...]
    units: str = "m"

    @property
    def demos(self) -> FloatArray:
        """The trimmed demonstrations (n, K, 3): what every method is judged on."""
        head, tail = self.trim
        return self.raw[:, head : self.raw.shape[1] - tail]


def load_sets(
    *, real: bool = True, synthetic: bool = True
) -> tuple[list[DemoSet], list[str]]:
    """Return the sets, and messages about the ones skipped."""
    sets: list[DemoSet] = []
    skipped: list[str] = []
    if real:
        if tlgc.data.paper_data_dir() is None:
            skipped.append(
                "the paper's five datasets are absent (set $TLGC_DEMOS_DIR or place "
                "them in ../shared/data/tlgc-demos): skipping "
                + ", ".join(tlgc.data.PAPER_DATASETS)
            )
        else:
            for name in tlgc.data.PAPER_DATASETS:
                demos, trim = tlgc.data.load_paper_dataset(name)
                units = "set units" if name == "synthetic0" else "m"
                sets.append(DemoSet(name, "real", demos, trim, REAL_SETTINGS, units))
    if synthetic:
        for name, kind, n_demos, seed in SYNTHETIC:
            demos = tlgc.data.synthetic_demos(
                kind,  # type: ignore[arg-type]
                n_demos=n_demos,
                n_points=SYNTHETIC_POINTS,
                rng=np.random.default_rng(seed),
            )
            sets.append(
                DemoSet(name, "synthetic", np.stack(demos), (0, 0), SYNTHETIC_SETTINGS)
            )
    return sets, skipped


def start_weights(demo_set: DemoSet, n_starts: int = N_STARTS) -> FloatArray:
    """The convex weights (n_starts, n_demos) of the starts among the demos' firsts.

    Each demo's own first point (the first ``n_starts`` demos at most: rows of
    the identity), then Dirichlet(1, ..., 1) weights, seeded by the set's name.
    """
    n = demo_set.demos.shape[0]
    own = np.eye(n)[:n_starts]
    rng = np.random.default_rng(zlib.crc32(demo_set.name.encode()))
    weights = rng.dirichlet(np.ones(n), size=n_starts - len(own))
    return np.concatenate((own, weights))


def start_points(demo_set: DemoSet, n_starts: int = N_STARTS) -> FloatArray:
    """The starts (n_starts, 3) every method gets on this set.

    Each demo's own first point, then convex combinations of all the demos'
    first points (:func:`start_weights`).
    """
    firsts = demo_set.demos[:, 0]
    weights = start_weights(demo_set, n_starts)
    n_own = min(n_starts, len(firsts))
    return np.concatenate((firsts[:n_own], weights[n_own:] @ firsts))
