"""Where the demonstrations cross the section planes (paper §4.1.2), all at once.

Notation: ``demos`` has shape ``(n_demos, n_points, 3)`` (aligned), the directrix
``c`` shape ``(n_points, 3)``, tangents ``t`` shape ``(n_points, 3)``. The
*effective points* of section ``i`` are where each demonstration crosses the plane
through ``c_i`` normal to ``t_i``; in local (n, b) coordinates (the plane's
normal and binormal) they have shape ``(n_points, m, 2)``. A sample's *local
section* is its nearest directrix sample on its own pass of the skill.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from tlgc._scratch import BLOCK, scratch
from tlgc.nearest_sections import local_sections

__all__ = ["effective_points", "local_coordinates", "local_sections", "section_points"]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]

# Sections tested on either side of a segment's local sections, and the sections
# of every segment tested on a dense grid (the rest are listed).
_BAND = 2
_ROUNDS = 2 * _BAND + 2


def effective_points(
    demos: FloatArray, directrix: FloatArray, t: FloatArray
) -> FloatArray:
    """Return where each demonstration crosses each section plane.

    Of a demonstration's local crossings of a plane (see :func:`section_points`),
    the one nearest ``c_i`` is its effective point.

    Parameters
    ----------
    demos : array, shape (n_demos, n_points, 3)
    directrix : array, shape (n_points, 3)
    t : array, shape (n_points, 3)
        Unit tangents of the directrix.

    Returns
    -------
    array, shape (n_points, n_demos, 3)
        Effective points in world coordinates, [m]; each lies on its plane.
    """
    n_demos, n_points, _ = demos.shape
    demo, section, points = _all_crossings(demos, directrix, t)
    dist = np.linalg.norm(points - directrix[section], axis=1)
    key = demo * n_points + section
    order = np.lexsort((dist, key))
    first = order[np.unique(key[order], return_index=True)[1]]
    out = np.empty((n_points, n_demos, 3))
    out[section[first], demo[first]] = points[first]
    return out


def section_points(
    demos: FloatArray, directrix: FloatArray, t: FloatArray
) -> FloatArray:
    """Return every local crossing of every demonstration with each section plane.

    A sample's *local* section is the nearest directrix sample found by walking
    from its own time index (the demonstrations are time-aligned), so a loop's
    other pass never captures it. Each segment of a demonstration is tested
    against the planes of its end samples' local sections (and
    :data:`_BAND` more on either side). A demonstration that wiggles across a
    plane crosses it several times, and a section must enclose all of them for
    the demonstration to lie inside. A demonstration that does not cross a plane
    at all (it starts after the first section or ends before the last)
    contributes its sample nearest that section, projected onto the plane along
    ``t_i``. Cost is linear in ``n_points`` and ``n_demos``.

    Parameters
    ----------
    demos : array, shape (n_demos, n_points, 3)
    directrix : array, shape (n_points, 3)
    t : array, shape (n_points, 3)

    Returns
    -------
    array, shape (n_points, m, 3)
        ``m >= n_demos`` crossing points per section, [m]; rows are padded by
        repeating their first point. A view of a ``(3, n_points, m)`` array:
        each coordinate is contiguous.
    """
    n_demos, n_points, _ = demos.shape
    nearest, x, segment, section, f0, f1 = _crossings(demos, directrix, t)
    columns = _crossing_points(x, segment, f0, f1)
    # Crossings by section, then by segment (demo, then sample); a demo's
    # stand-in for a plane it does not cross after them, by demo. The keys are
    # distinct, so any sort gives the order (a stable one is the fastest here:
    # the keys come in ascending runs).
    n_samples = n_demos * n_points
    key = section * (n_samples + n_demos) + segment
    miss_demo, missing, stand_in = _stand_ins(
        demos, directrix, t, nearest, segment // n_points, section
    )
    if len(missing):
        last = missing * (n_samples + n_demos) + n_samples + miss_demo
        key = np.concatenate((key, last))
        section = np.concatenate((section, missing))
        columns = [np.concatenate((c, stand_in[:, k])) for k, c in enumerate(columns)]
    order = np.argsort(key, kind="stable")
    section = section[order]
    counts = np.bincount(section, minlength=n_points)
    starts = np.cumsum(counts) - counts
    width = int(counts.max())
    # Coordinates along axis 0, each (n_points, m) block filled column by column.
    out = np.empty((3, n_points, width))
    flat = section * width + np.arange(len(section)) - starts[section]
    for k in range(3):
        ranked = columns[k][order]
        out[k] = ranked[starts][:, None]
        out[k].reshape(-1)[flat] = ranked
    return np.moveaxis(out, 0, -1)


def _all_crossings(
    demos: FloatArray, directrix: FloatArray, t: FloatArray
) -> tuple[IntArray, IntArray, FloatArray]:
    """All local crossings: (demo index, section index, crossing point (m, 3)).

    In the order of (segment, section), segments ordered by demo then sample;
    each demonstration's stand-ins for planes it does not cross after them.
    """
    n_points = len(directrix)
    nearest, x, segment, section, f0, f1 = _crossings(demos, directrix, t)
    order = np.argsort(segment, kind="stable")
    segment, section, f0, f1 = segment[order], section[order], f0[order], f1[order]
    points = np.stack(_crossing_points(x, segment, f0, f1), axis=1)
    demo = segment // n_points
    miss_demo, missing, stand_in = _stand_ins(
        demos, directrix, t, nearest, demo, section
    )
    if len(missing):
        demo = np.concatenate((demo, miss_demo))
        section = np.concatenate((section, missing))
        points = np.concatenate((points, stand_in))
    return demo, section, points


def _crossings(
    demos: FloatArray, directrix: FloatArray, t: FloatArray
) -> tuple[IntArray, list[FloatArray], IntArray, IntArray, FloatArray, FloatArray]:
    """Local sections, the demos' coordinates (flat), then every local crossing.

    A crossing is its segment, section, and ``f0``, ``f1``: ``(x - c) . t`` of
    the segment's ends. The crossings
    come block by block of segments, each block's by section offset then
    segment, then those listed.
    """
    n_demos, n_points, _ = demos.shape
    nearest = local_sections(demos, directrix)
    lo = np.maximum(np.minimum(nearest[:, :-1], nearest[:, 1:]) - _BAND, 0).ravel()
    hi = np.minimum(
        np.maximum(nearest[:, :-1], nearest[:, 1:]) + _BAND, n_points - 1
    ).ravel()
    # Segment g joins samples g and g + 1 of the flattened demos; segments that
    # would join two demonstrations are not formed.
    seg_index = (
        np.arange(n_demos)[:, None] * n_points + np.arange(n_points - 1)
    ).ravel()
    x = [np.ascontiguousarray(demos[..., k]).ravel() for k in range(3)]
    cs = [np.ascontiguousarray(directrix[:, k]) for k in range(3)]
    ts = [np.ascontiguousarray(t[:, k]) for k in range(3)]
    # The first _ROUNDS sections of every segment on a dense grid, block by
    # block; the rest (segments whose local sections are far apart) listed.
    parts = []
    # Blocks of about BLOCK entries, equal in size (a small last block costs as
    # many numpy calls as a full one).
    n_blocks = max(1, round(len(lo) * _ROUNDS / BLOCK))
    rows = max(1, -(-len(lo) // n_blocks))
    for g0 in range(0, len(lo), rows):
        parts.append(_dense_crossings(x, cs, ts, seg_index, lo, hi, g0, rows))
    parts.append(_listed_crossings(x, cs, ts, seg_index, lo, hi))
    segment, section, f0, f1 = (np.concatenate(a) for a in zip(*parts, strict=True))
    return nearest, x, segment, section, f0, f1


def _crossing_points(
    x: list[FloatArray], segment: IntArray, f0: FloatArray, f1: FloatArray
) -> list[FloatArray]:
    """Where each segment crosses its plane: three coordinate arrays (m,)."""
    frac = f0 / (f0 - f1)
    out = []
    for xk in x:
        a, b = xk[segment], xk[segment + 1]
        out.append(a + frac * (b - a))
    return out


def _stand_ins(
    demos: FloatArray,
    directrix: FloatArray,
    t: FloatArray,
    nearest: IntArray,
    demo: IntArray,
    section: IntArray,
) -> tuple[IntArray, IntArray, FloatArray]:
    """Demo and section of each plane a demo does not cross, and its stand-in (m, 3).

    The stand-in is the demo's sample nearest that section projected onto its
    plane along ``t_i``.
    """
    n_demos, n_points, _ = demos.shape
    # Flat indices: 2-D ones cost several times more.
    crossed = np.zeros(n_demos * n_points, dtype=bool)
    crossed[demo * n_points + section] = True
    absent = np.flatnonzero(~crossed)
    miss_demo = absent // n_points
    missing = absent - miss_demo * n_points
    if not len(missing):
        return miss_demo, missing, np.empty((0, 3))
    pick = _nearest_samples(nearest, miss_demo, missing)
    q = demos[miss_demo, pick]
    f = np.einsum("ij,ij->i", q - directrix[missing], t[missing])
    return miss_demo, missing, q - f[:, None] * t[missing]


Crossings = tuple[IntArray, IntArray, FloatArray, FloatArray]


def _plane_values(
    x: list[FloatArray],
    cs: list[FloatArray],
    ts: list[FloatArray],
    samples: tuple[IntArray, ...],
    section: IntArray,
) -> list[FloatArray]:
    """``(x - c) . t`` of each sample set against sections, summed as (0 + 2) + 1.

    Every array of ``samples`` has shape (m,); ``section`` (m,) or (rounds, m).
    """
    c = [col.take(section, mode="clip") for col in cs]
    v = [col.take(section, mode="clip") for col in ts]
    out = []
    for sample in samples:
        p = [col.take(sample, mode="clip") for col in x]
        out.append((p[0] - c[0]) * v[0] + (p[2] - c[2]) * v[2] + (p[1] - c[1]) * v[1])
    return out


def _crossing_mask(f0: FloatArray, f1: FloatArray) -> npt.NDArray[np.bool_]:
    # A segment ending on the plane and the next one starting there would count
    # the same crossing twice; the half-open test counts it once.
    return np.asarray(((f0 <= 0.0) & (f1 > 0.0)) | ((f0 >= 0.0) & (f1 < 0.0)))


def _dense_crossings(
    x: list[FloatArray],
    cs: list[FloatArray],
    ts: list[FloatArray],
    seg_index: IntArray,
    lo: IntArray,
    hi: IntArray,
    g0: int,
    rows: int,
) -> Crossings:
    """Crossings of segments ``g0:g0 + rows`` with their first ``_ROUNDS`` sections.

    :func:`_plane_values` and :func:`_crossing_mask` computed into this
    thread's buffers (the same numbers).
    """
    seg = seg_index[g0 : g0 + rows]
    shape = (_ROUNDS, len(seg))
    ints, floats, flags = scratch("dense", shape, 1, 9, 3)
    section = ints[0]
    np.add(lo[g0 : g0 + rows], np.arange(_ROUNDS)[:, None], out=section)
    c, v, (f0, f1, term) = floats[:3], floats[3:6], floats[6:]
    for k in range(3):
        cs[k].take(section, out=c[k], mode="clip")
        ts[k].take(section, out=v[k], mode="clip")
    for f, sample in ((f0, seg), (f1, seg + 1)):
        p = [col.take(sample, mode="clip") for col in x]
        # (p0 - c0) v0 + (p2 - c2) v2 + (p1 - c1) v1, in that order.
        for k, out in ((0, f), (2, term), (1, term)):
            np.subtract(p[k], c[k], out=out)
            np.multiply(out, v[k], out=out)
            if k:
                np.add(f, term, out=f)
    hit, up, down = flags
    # ((f0 <= 0) & (f1 > 0)) | ((f0 >= 0) & (f1 < 0)), on the valid grid.
    np.less_equal(f0, 0.0, out=up)
    np.greater(f1, 0.0, out=hit)
    np.logical_and(up, hit, out=up)
    np.greater_equal(f0, 0.0, out=down)
    np.less(f1, 0.0, out=hit)
    np.logical_and(down, hit, out=down)
    np.logical_or(up, down, out=hit)
    np.less_equal(section, hi[g0 : g0 + rows], out=up)
    np.logical_and(hit, up, out=hit)
    # By section offset, then segment: flat indices are far cheaper than 2-D ones.
    flat = np.flatnonzero(hit)
    col = flat - (flat // len(seg)) * len(seg)
    return seg[col], section.ravel()[flat], f0.ravel()[flat], f1.ravel()[flat]


def _listed_crossings(
    x: list[FloatArray],
    cs: list[FloatArray],
    ts: list[FloatArray],
    seg_index: IntArray,
    lo: IntArray,
    hi: IntArray,
) -> Crossings:
    """Crossings of segments with their sections past the first ``_ROUNDS``."""
    counts = np.maximum(hi - lo + 1 - _ROUNDS, 0)
    rows = np.flatnonzero(counts)
    counts = counts[rows]
    owner = np.repeat(rows, counts)
    segment = seg_index[owner]
    section = (
        lo[owner]
        + _ROUNDS
        + np.arange(counts.sum())
        - np.repeat(np.cumsum(counts) - counts, counts)
    )
    f0, f1 = _plane_values(x, cs, ts, (segment, segment + 1), section)
    hit = np.flatnonzero(_crossing_mask(f0, f1))
    return segment[hit], section[hit], f0[hit], f1[hit]


def _nearest_samples(
    nearest: IntArray, miss_demo: IntArray, missing: IntArray
) -> IntArray:
    """Return the sample of each demo whose local section is nearest a missing one.

    First of equals, by one sorted search over every demonstration: demo ``j``'s
    local sections are keyed ``j * n_points + section``.
    """
    n_demos, n_points = nearest.shape
    keys = (np.arange(n_demos)[:, None] * n_points + nearest).ravel()
    order = np.argsort(keys, kind="stable")
    ranked = keys[order]
    base = miss_demo * n_points
    query = base + missing
    last = base + n_points - 1
    right = np.minimum(np.maximum(np.searchsorted(ranked, query), base), last)
    left = np.minimum(np.maximum(right - 1, base), last)
    left = order[np.searchsorted(ranked, ranked[left])]
    right = order[np.searchsorted(ranked, ranked[right])]
    flat = nearest.ravel()
    d_left = np.abs(flat[left] - query + base)
    d_right = np.abs(flat[right] - query + base)
    tie = d_left == d_right
    pick = np.where(
        d_left < d_right, left, np.where(tie, np.minimum(left, right), right)
    )
    return np.asarray(pick - base, dtype=np.intp)


def local_coordinates(
    points: FloatArray, directrix: FloatArray, world_R_frame: FloatArray
) -> FloatArray:
    """Return ``(x, y)`` of points in each section's (n, b) plane.

    Parameters
    ----------
    points : array, shape (n_points, m, 3)
    directrix : array, shape (n_points, 3)
    world_R_frame : array, shape (n_points, 3, 3)

    Returns
    -------
    array, shape (n_points, m, 2)
    """
    offset = [points[..., k] - directrix[:, k, None] for k in range(3)]
    out = np.empty((*points.shape[:2], 2))
    for d in (0, 1):
        # In einsum's order for this product: ((0) + (1)) + (2).
        axis = world_R_frame[:, :, 1 + d]
        out[..., d] = (
            offset[0] * axis[:, 0, None]
            + offset[1] * axis[:, 1, None]
            + offset[2] * axis[:, 2, None]
        )
    return out
