"""The fast membership ratio against a plain reference of the same walk and ratio.

The reference is the walk as first written (jumps, then one unit step at a
time for every point) and every candidate pair evaluated on its own: the
module must give the same pairs and the same ratios, to the bit.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import pytest
from scipy.spatial import cKDTree

import tlgc
from tlgc import _section_planes as sp
from tlgc import _section_ratio as sr

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]


def _f(p: sp.Planes, x: FloatArray, j: IntArray, row: int = 0) -> FloatArray:
    """``axis_j . x - dot_j`` in the reference's order (tangent, or n / b rows)."""
    if row == 0:
        a, d = p.tangent[:3], p.tangent[3]
    else:
        a, d = p.frame[row - 1 : 6 : 2], p.frame[5 + row]
    return x[0] * a[0, j] + x[1] * a[1, j] + x[2] * a[2, j] - d[j]


def _walk(p: sp.Planes, x: FloatArray, j: IntArray) -> IntArray:
    j = np.clip(j, 0, p.top)
    todo = np.arange(x.shape[1])
    before = j.copy()
    for _ in range(sr._JUMPS):
        jt = j[todo]
        f = _f(p, x[:, todo], jt)
        nxt = np.clip(np.searchsorted(p.u, p.u[jt] + f) - 1, 0, p.top)
        j[todo] = nxt
        go = (nxt != jt) & (nxt != before[todo])
        before[todo] = jt
        todo = todo[go]
        if len(todo) == 0:
            break
    return _steps(p, x, j)


def _steps(p: sp.Planes, x: FloatArray, j: IntArray) -> IntArray:
    todo = np.arange(x.shape[1])
    before = j.copy()
    for _ in range(sr._STEPS):
        jt = j[todo]
        xt = x[:, todo]
        f0, f1 = _f(p, xt, jt), _f(p, xt, jt + 1)
        move = (f1 > 0.0).astype(np.intp) - (f0 < 0.0).astype(np.intp)
        move[f0 * f1 <= 0.0] = 0
        nxt = np.clip(jt + move, 0, p.top)
        go = (nxt != jt) & (nxt != before[todo])
        j[todo] = np.where(nxt == before[todo], jt, nxt)
        before[todo] = jt
        todo = todo[go]
        if len(todo) == 0:
            break
    return j


def _pair(
    model: tlgc.GeneralizedCylinder, p: sp.Planes, x: FloatArray, j: IntArray
) -> FloatArray:
    f0, f1 = _f(p, x, j), _f(p, x, j + 1)
    denom = f0 - f1
    s = np.divide(f0, denom, out=np.zeros_like(f0), where=denom != 0.0)
    lx = (1.0 - s) * _f(p, x, j, 1) + s * _f(p, x, j + 1, 1)
    ly = (1.0 - s) * _f(p, x, j, 2) + s * _f(p, x, j + 1, 2)
    # The radius toward the point: radius_at of its angle, to round-off
    # (test_cross_sections checks every kind).
    rho = (1.0 - s) * model.sections.radius_toward(j, lx, ly)
    rho += s * model.sections.radius_toward(j + 1, lx, ly)
    r = np.sqrt(lx * lx + ly * ly) / (rho * (1.0 + sp.SLACK))
    return np.where(f0 * f1 <= 0.0, r, np.inf)


def _any_pair(
    model: tlgc.GeneralizedCylinder, p: sp.Planes, points: FloatArray
) -> FloatArray:
    reach = sp.pair_reach(model, p)
    found = cKDTree(p.centres[:-1]).query_ball_point(points, r=float(reach.max()))
    out = np.full(len(points), np.inf)
    for i, pairs in enumerate(found):
        j = np.asarray(pairs, dtype=np.intp)
        j = j[np.linalg.norm(points[i] - p.centres[j], axis=1) <= reach[j]]
        if len(j):
            x = np.ascontiguousarray(np.repeat(points[i : i + 1], len(j), 0).T)
            out[i] = _pair(model, p, x, j).min()
    return out


def reference(
    model: tlgc.GeneralizedCylinder, points: FloatArray, hint: IntArray
) -> tuple[FloatArray, IntArray]:
    """:func:`tlgc._section_ratio.ratios_and_pairs` as first written."""
    p = sp.planes(model)
    x = np.ascontiguousarray(points.T)
    j = _walk(p, x, np.asarray(hint, dtype=np.intp).copy())
    best = _pair(model, p, x, j)
    todo = np.flatnonzero(best > 1.0)
    for shift in range(-sr.AROUND, sr.AROUND + 1):
        if shift == 0 or len(todo) == 0:
            continue
        jj = np.clip(j[todo] + shift, 0, p.top)
        best[todo] = np.minimum(best[todo], _pair(model, p, x[:, todo], jj))
    todo = np.flatnonzero(best > 1.0)
    if len(todo):
        best[todo] = np.minimum(best[todo], sr.lead_ratio(model, points[todo]))
    todo = np.flatnonzero(~np.isfinite(best))
    if len(todo):
        best[todo] = _any_pair(model, p, points[todo])
    return best, j


def _points(
    model: tlgc.GeneralizedCylinder, rng: np.random.Generator, m: int
) -> tuple[FloatArray, IntArray]:
    """Points around the cylinder: inside, outside, in the leads, far; and hints."""
    k = model.n_points
    c, frames = model.directrix[:k], model.frames[:k]
    r_max = float(model.sections.max_radius().max())
    i = rng.integers(0, k, m)
    i[: m // 10] = 0
    i[m // 10 : m // 5] = k - 1
    r = r_max * rng.uniform(0.0, 2.5, m)
    theta = rng.uniform(0.0, 2.0 * np.pi, m)
    along = rng.normal(0.0, 0.3 * r_max, m)
    along[: m // 10] = -rng.uniform(0.0, 1.5, m // 10) * max(model.lead[0], r_max)
    along[m // 10 : m // 5] = rng.uniform(0.0, 1.5, m // 10) * max(model.lead[1], r_max)
    pts = (
        c[i]
        + frames[i, :, 0] * along[:, None]
        + frames[i, :, 1] * (r * np.cos(theta))[:, None]
        + frames[i, :, 2] * (r * np.sin(theta))[:, None]
    )
    pts[-m // 20 :] += rng.normal(0.0, 20.0 * r_max, (m // 20, 3))
    hint = i.copy()
    hint[::3] = rng.integers(-5, k + 5, len(hint[::3]))
    return pts, hint


def test_same_pairs_and_ratios_as_the_reference(
    reach_model: tlgc.GeneralizedCylinder,
) -> None:
    rng = np.random.default_rng(3)
    points, hint = _points(reach_model, rng, 6000)
    want_r, want_j = reference(reach_model, points, hint)
    got_r, got_j = sr.ratios_and_pairs(reach_model, points, hint)
    np.testing.assert_array_equal(got_j, want_j)
    np.testing.assert_array_equal(got_r, want_r)
    p = sp.planes(reach_model)
    x = np.ascontiguousarray(points.T)
    np.testing.assert_array_equal(sr.walk(p, x, hint), want_j)
    assert (want_r > 1.0).any()
    assert (want_r <= 1.0).any()


def test_steps_as_one_at_a_time(reach_model: tlgc.GeneralizedCylinder) -> None:
    rng = np.random.default_rng(6)
    points, _ = _points(reach_model, rng, 4000)
    p = sp.planes(reach_model)
    x = np.ascontiguousarray(points.T)
    settled = sr.walk(p, x, np.zeros(len(points), dtype=np.intp))
    # Starts up to twice the steps allowed away: some run out of steps.
    start = np.clip(
        settled + rng.integers(-2 * sr._STEPS, 2 * sr._STEPS, 4000), 0, p.top
    )
    want = _steps(p, x, start.copy())
    got, f0, f1 = sr._steps(p, x, start.copy())
    np.testing.assert_array_equal(got, want)
    np.testing.assert_array_equal(f0, _f(p, x, want))
    np.testing.assert_array_equal(f1, _f(p, x, want + 1))
    assert (np.abs(want - start) == sr._STEPS).any()


@pytest.mark.parametrize("kind", ["circle", "spline"])
def test_same_as_the_reference_on_reproductions_in_blocks(kind: str) -> None:
    demos = tlgc.data.synthetic_demos(
        "helix", n_demos=4, n_points=400, rng=np.random.default_rng(2)
    )
    model = tlgc.encode(np.stack(demos), cross_section=kind, trim=(5, 1))
    rng = np.random.default_rng(4)
    starts = tlgc.sample_starts(model, 120, rng)
    paths = tlgc.reproduce(model, starts, correspondence="polar", outside="clamp")
    k = model.n_points
    c = model.directrix[:k]
    # Paths and paths pushed out across the boundary: more than one block.
    points = np.concatenate((paths, c + 1.3 * (paths - c))).reshape(-1, 3)
    hint = np.tile(np.arange(k), 2 * len(starts))
    assert len(points) > sr.CHUNK
    want_r, want_j = reference(model, points, hint)
    got_r, got_j = sr.ratios_and_pairs(model, points, hint)
    np.testing.assert_array_equal(got_j, want_j)
    np.testing.assert_array_equal(got_r, want_r)


@pytest.mark.parametrize("spread", ["even", "uneven", "repeated", "two"])
def test_position_is_searchsorted(spread: str) -> None:
    rng = np.random.default_rng(5)
    if spread == "even":
        inner = np.cumsum(rng.uniform(0.9, 1.1, 500))
    elif spread == "uneven":
        inner = np.cumsum(np.concatenate((rng.uniform(0, 1e-6, 300), [5.0])))
        inner = np.concatenate((inner, inner[-1] + np.cumsum(rng.exponential(1, 200))))
    elif spread == "repeated":
        inner = np.repeat(np.cumsum(rng.uniform(0.5, 1.0, 100)), 4)
    else:
        inner = np.array([1.0, 2.0])
    model_planes = sp.Planes(
        np.empty((5, 0)),
        np.empty((8, 0)),
        np.empty(0),
        np.empty((0, 3)),
        *sp.lookup(inner),
    )
    keys = np.concatenate(
        (
            rng.uniform(inner[0] - 2.0, inner[-1] + 2.0, 20000),
            inner,
            np.nextafter(inner, np.inf),
            np.nextafter(inner, -np.inf),
            [np.inf, -np.inf, np.nan, 0.0],
        )
    )
    np.testing.assert_array_equal(
        sp.position(model_planes, keys), np.searchsorted(inner, keys)
    )


@pytest.mark.parametrize("section", ["circle", "ellipse", "spline"])
def test_held_points_are_inside_and_guessed_pairs_hold_joined_paths(
    section: str,
) -> None:
    demos = tlgc.data.synthetic_demos(
        "reach", n_demos=5, n_points=200, rng=np.random.default_rng(7)
    )
    model = tlgc.encode(demos, cross_section=section)
    rng = np.random.default_rng(3)
    # Points about the skill, inside and out, with pairs near and far off.
    index = rng.integers(0, model.n_points, 4000)
    radius = model.sections.max_radius()[index]
    points = model.directrix[index] + rng.normal(size=(4000, 3)) * radius[:, None]
    pairs = index + rng.integers(-8, 9, 4000)
    held = sr.held(model, points, pairs)
    inside = tlgc.contains(model, points)
    assert held.any()
    assert not held.all()
    # Held means inside; the converse need not hold.
    assert not (held & ~inside).any()
    assert (sr.ratios(model, points[held], index[held]) <= 1.0).all()


@pytest.mark.parametrize("section", ["circle", "ellipse", "spline"])
def test_held_is_its_pairs_one_by_one(section: str) -> None:
    # The guessed pair, then its neighbours, then the lead-in or lead-out, each
    # asked on its own by the reference's ratio: held is their union. Guesses
    # one pair short (the first pass also asks the next pair) and off by more.
    demos = tlgc.data.synthetic_demos(
        "reach", n_demos=5, n_points=200, rng=np.random.default_rng(8)
    )
    model = tlgc.encode(demos, cross_section=section)
    p = sp.planes(model)
    rng = np.random.default_rng(4)
    index = rng.integers(0, model.n_points, 3000)
    radius = model.sections.max_radius()[index]
    points = model.directrix[index] + rng.normal(size=(3000, 3)) * radius[:, None]
    guess = index + rng.choice([-1, 0, 1, 3, -7], 3000)
    x = np.ascontiguousarray(points.T)
    j = np.clip(guess, 0, p.top)
    expected = _pair(model, p, x, j) <= 1.0
    for shift in sr._NEAR_PAIRS:
        expected |= _pair(model, p, x, np.clip(j + shift, 0, p.top)) <= 1.0
    expected |= sr.lead_ratio(model, points) <= 1.0
    got = sr.held(model, points, guess)
    np.testing.assert_array_equal(got, expected)
    # Both passes and the lead's are taken.
    first = _pair(model, p, x, j) <= 1.0
    assert (expected & ~first).sum() > 10


def test_a_sideways_join_from_the_first_plane_is_held_inside() -> None:
    # Starts on the first plane near its boundary, joined onto the directrix:
    # the join runs sideways (no depth), through a section that narrows.
    demos = tlgc.data.synthetic_demos(
        "reach", n_demos=5, n_points=200, rng=np.random.default_rng(1)
    )
    model = tlgc.encode(demos, cross_section="circle")
    theta = np.linspace(0.0, 2.0 * np.pi, 32, endpoint=False)
    rho = model.sections.radius_at(np.zeros(len(theta), dtype=np.intp), theta)
    frame = model.frames[0]
    starts = (
        model.directrix[0]
        + (0.99 * rho * np.cos(theta))[:, None] * frame[:, 1]
        + (0.99 * rho * np.sin(theta))[:, None] * frame[:, 2]
    )
    paths = np.repeat(model.directrix[None], len(theta), axis=0)
    joined = tlgc.approach.join_inside(model, paths.copy(), starts)
    np.testing.assert_array_equal(joined[:, 0], starts)
    assert tlgc.contains(model, joined.reshape(-1, 3)).all()
    # The check drew in only the rows the join took out (6 of these 32).
    plain = tlgc.approach.join_start(model, paths, starts)
    inside = tlgc.contains(model, plain.reshape(-1, 3)).reshape(plain.shape[:2])
    leaving = ~inside.all(axis=1)
    assert leaving.any()
    np.testing.assert_array_equal(joined[~leaving], plain[~leaving])
