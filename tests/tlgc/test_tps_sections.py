"""The TPS section map against the one it replaced, kept here.

:func:`tlgc._tps_sections.map_sections` maps spline sections in blocks, with
their samples kept per model, and builds the image's knot table only when it is
used; it must give the same pieces to the bit as the former single-pass map
(copied below unchanged, apart from names), the same circles and ellipses, and
knot tables and start angles to round-off (they are now those of the enlarged
pieces, not of the pieces before the enlargement).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import tlgc
from tlgc import frames
from tlgc._tps import ThinPlateSpline, thin_plate_spline
from tlgc._tps_sections import linear_image, map_sections
from tlgc.cross_sections import CrossSections, SplineSections
from tlgc.generalize import untrimmed_directrix
from tlgc.spline_sections import _knot_table

FloatArray = np.ndarray
IntArray = np.ndarray
_RING = 16  # boundary samples per circle or ellipse, as the module's


# --- the former section map --------------------------------------------------------


def former_boundary_samples(
    sections: CrossSections, middles: bool = False
) -> tuple[FloatArray, FloatArray]:
    """Local boundary samples (n, m, 2) and their weights (n, m) (0: padding)."""
    n = sections.n_sections
    if isinstance(sections, SplineSections):
        pieces = np.arange(sections.coefs.shape[1]) < sections.n_pieces[:, None]
        if not middles:
            return np.array(sections.coefs[:, :, 0]), pieces.astype(np.float64)
        h = 0.5 * np.diff(sections.breaks, axis=1)
        local = np.empty((*sections.coefs.shape[:2], 2))
        for axis in (0, 1):
            a0, a1, a2, a3 = (sections.coefs[:, :, d, axis] for d in range(4))
            local[..., axis] = a0 + h * (a1 + h * (a2 + h * a3))
        return local, pieces.astype(np.float64)
    theta = (np.arange(_RING) + 0.5) * (2.0 * np.pi / _RING)
    index = np.broadcast_to(np.arange(n)[:, None], (n, _RING))
    rho = sections.radius_at(index, np.broadcast_to(theta, (n, _RING)))
    local = np.stack((rho * np.cos(theta), rho * np.sin(theta)), axis=-1)
    return local, np.ones((n, _RING))


def former_mapped(model, z, centres, world_R_frame, rows, local):
    return z.in_planes(
        model.directrix[rows],
        model.frames[rows, :, 1:],
        local[..., 0],
        local[..., 1],
        centres[rows],
        world_R_frame[rows, :, 1:],
    )


def former_map_sections(
    model: tlgc.GeneralizedCylinder,
    z: ThinPlateSpline,
    centres: FloatArray,
    world_R_frame: FloatArray,
) -> CrossSections:
    sec = model.sections
    n = sec.n_sections
    local, weight = former_boundary_samples(sec)
    every = np.arange(n)
    u, v = former_mapped(model, z, centres, world_R_frame, every, local)
    x, y = local[..., 0], local[..., 1]
    xw, yw = x * weight, y * weight
    gram = np.stack(
        (
            np.stack(((xw * x).sum(1), (xw * y).sum(1)), 1),
            np.stack(((yw * x).sum(1), (yw * y).sum(1)), 1),
        ),
        1,
    )
    cross = np.stack(
        (
            np.stack(((u * xw).sum(1), (u * yw).sum(1)), 1),
            np.stack(((v * xw).sum(1), (v * yw).sum(1)), 1),
        ),
        1,
    )
    linear = cross @ np.linalg.inv(gram)
    det = linear[:, 0, 0] * linear[:, 1, 1] - linear[:, 0, 1] * linear[:, 1, 0]
    if (det <= 0.0).any():
        i = int(np.argmax(det <= 0.0))
        raise tlgc.InvalidInput(
            f"target: the TPS map folds the cylinder at section {i}"
        )
    new = linear_image(sec, linear)
    lin_u = linear[:, 0, 0, None] * x + linear[:, 0, 1, None] * y
    lin_v = linear[:, 1, 0, None] * x + linear[:, 1, 1, None] * y
    miss = (np.sqrt((u - lin_u) ** 2 + (v - lin_v) ** 2) * weight).max(axis=1)
    rows = np.flatnonzero(miss > 1e-9 * np.abs(local).max(axis=(1, 2)))
    if len(rows) == 0:
        return new
    every_row = len(rows) == n
    if not every_row:
        u, v, weight = u[rows], v[rows], weight[rows]
    if isinstance(sec, SplineSections):
        mid, mid_weight = former_boundary_samples(sec, middles=True)
        mu, mv = former_mapped(
            model, z, centres, world_R_frame, rows, mid if every_row else mid[rows]
        )
        u, v = np.hstack((u, mu)), np.hstack((v, mv))
        weight = np.hstack((weight, mid_weight if every_row else mid_weight[rows]))
        inv = np.linalg.inv(linear if every_row else linear[rows])
        u, v = (
            inv[:, 0, 0, None] * u + inv[:, 0, 1, None] * v,
            inv[:, 1, 0, None] * u + inv[:, 1, 1, None] * v,
        )
    real = weight > 0.0
    if not real.all():
        some = np.argmax(real, axis=1)[:, None]
        u = np.where(real, u, np.take_along_axis(u, some, axis=1))
        v = np.where(real, v, np.take_along_axis(v, some, axis=1))
    index = np.broadcast_to(rows[:, None], u.shape)
    if isinstance(sec, SplineSections):
        bound = sec.radius_toward(index, u, v)
    else:
        bound = new.radius_at(index, np.arctan2(v, u))
    factor = np.ones(n)
    reach = np.sqrt(u * u + v * v)
    factor[rows] = np.maximum((weight * reach / bound).max(axis=1), 1.0)
    return new if (factor == 1.0).all() else new.scaled(factor)


# --- the comparison --------------------------------------------------------------


def _odd_splines(
    model: tlgc.GeneralizedCylinder, seed: int
) -> tlgc.GeneralizedCylinder:
    """The model with star-shaped loops of 6..24 vertices, a third of them small."""
    rng = np.random.default_rng(seed)
    n = model.sections.n_sections
    counts = rng.integers(6, 25, n)
    loops = np.zeros((n, 24, 2))
    for i, c in enumerate(counts):
        a = np.linspace(-np.pi, np.pi, c, endpoint=False)
        a += rng.uniform(-0.3, 0.3, c) * 2.0 * np.pi / c
        rho = rng.uniform(0.04, 0.05, c) * (
            10.0 ** rng.uniform(-4, 0) if i % 3 == 0 else 1
        )
        loops[i, :c] = rho[:, None] * np.stack((np.cos(a), np.sin(a)), 1)
    return dataclasses.replace(model, sections=SplineSections.from_loops(loops, counts))


def _inputs(model: tlgc.GeneralizedCylinder, z: ThinPlateSpline):
    full, head, _ = untrimmed_directrix(model)
    new = z(full)
    keep = slice(head, head + model.n_points)
    world_R_frame = frames.rotation_minimizing_frames(new)
    return new[keep], world_R_frame[keep]


def _landmark_sets(model: tlgc.GeneralizedCylinder):
    d = model.directrix
    k = model.n_points
    rng = np.random.default_rng(11)
    five = d[np.linspace(0, k - 1, 5).astype(int)]
    yield five, five + np.array([0.0, 0.0, 0.0, 0.0, 1.0])[:, None] * [0.1, 0.05, 0.0]
    for count in (1, 2, 3, 4, 5, 6):
        source = d[np.sort(rng.choice(k, count, replace=False))]
        yield source, source + rng.normal(scale=0.03, size=source.shape)


@pytest.mark.parametrize("kind", ["circle", "ellipse", "spline", "odd"])
def test_the_section_map_is_the_former_one(reach_demos, kind):
    model = tlgc.encode(reach_demos, cross_section="spline" if kind == "odd" else kind)
    if kind == "odd":
        model = _odd_splines(model, 5)
    theta = np.linspace(-3.1, 3.1, 17)
    for source, target in _landmark_sets(model):
        z = thin_plate_spline(source, target)
        centres, world_R_frame = _inputs(model, z)
        try:
            expected = former_map_sections(model, z, centres, world_R_frame)
        except tlgc.InvalidInput:
            with pytest.raises(tlgc.InvalidInput, match="folds"):
                map_sections(model, z, centres, world_R_frame)
            continue
        got = map_sections(model, z, centres, world_R_frame)
        assert type(got) is type(expected)
        if isinstance(got, SplineSections):
            for name in ("breaks", "coefs", "n_pieces"):
                np.testing.assert_array_equal(
                    getattr(got, name), getattr(expected, name)
                )
            turn = np.angle(np.exp(1j * (got.start_angle - expected.start_angle)))
            assert np.abs(turn).max() <= 1e-15
            np.testing.assert_allclose(
                got.knot_angles, expected.knot_angles, rtol=0, atol=1e-14
            )
            # The table is that of the pieces, as a fit through them makes it
            # (kept from the old loops where the map is a similarity).
            table, _ = _knot_table(got.breaks, got.coefs, got.n_pieces)
            np.testing.assert_allclose(got.knot_angles, table, rtol=0, atol=1e-11)
        else:
            for name, value in expected.to_arrays().items():
                np.testing.assert_array_equal(got.to_arrays()[name], value)
        np.testing.assert_allclose(
            got.radius_grid(theta), expected.radius_grid(theta), rtol=1e-13
        )


def test_the_samples_are_kept_while_the_model_lives(reach_demos):
    model = tlgc.encode(reach_demos, cross_section="spline")
    source = model.directrix[[0, 50, 100, 150, 199]]
    target = source + np.array([0.0, 0.0, 0.0, 0.0, 1.0])[:, None] * [0.05, 0.02, 0.0]
    first = tlgc.generalize(model, source, target, method="tps")
    again = tlgc.generalize(model, source, target, method="tps")
    np.testing.assert_array_equal(first.sections.coefs, again.sections.coefs)
    # Generalizing does not build the image's knot table; using it does.
    assert "knot_angles" not in vars(again.sections)
    tlgc.reproduce(again, target[0])
    assert "knot_angles" in vars(again.sections)
