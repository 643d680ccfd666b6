"""Walkable space: plan rasters without leaks, the plan file's errors, survey-learnt corridors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pocketnav.errors import InputError
from pocketnav.walkable import from_plan, segment_crossings
from pocketnav.walkable.plan import read_plan
from pocketnav.walkable.survey import fitted_stretch, from_corridors, learn_width

L_OUTLINE = [[0, 0], [20, 0], [20, 3], [3, 3], [3, 20], [0, 20]]


def test_plan_raster_blocks_walls_and_keeps_corridor():
    sp = from_plan([{"outline": L_OUTLINE, "walls": [[[10, 0], [10, 2]]]}])
    assert sp.is_free(np.array([[1.5, 10.0], [15.0, 1.5]])).all()
    assert not sp.is_free(np.array([[10.0, 15.0], [10.0, 1.0], [-1.0, 1.0]])).any()
    # the L's area less a thin band along its walls
    assert 0.8 * 111.0 < sp.area_m2() < 111.0
    # every cell centre closer than one cell to a wall is blocked (the leak-proof rule)
    ii, jj = np.nonzero(sp.free[0])
    c = sp.cell_m
    x = sp.origin_m[0] + (jj + 0.5) * c
    assert not np.any(np.abs(x[(sp.origin_m[1] + (ii + 0.5) * c) < 2] - 10.0) < c)


def test_wall_crossings_counts_exact_segments():
    sp = from_plan([{"outline": L_OUTLINE, "walls": []}])
    assert sp.wall_crossings(np.array([[1.5, 10.0], [1.5, 1.5], [10.0, 1.5]])) == 0
    assert sp.wall_crossings(np.array([[1.5, 10.0], [10.0, 1.5]])) == 2  # cuts the inner corner
    assert segment_crossings(np.array([[0, 0]]), np.array([[2, 2]]),
                             np.array([[0, 2, 2, 0]])).tolist() == [1]


def test_map_matching_moves_a_track_back_through_the_corridor():
    sp = from_plan([{"outline": L_OUTLINE, "walls": []}])
    raw = np.array([[5.0, 1.5], [8.0, 3.8], [11.0, 1.5]])  # the middle point is outside the L
    assert sp.wall_crossings(raw) > 0
    m = sp.match(raw)
    assert sp.is_free(m).all() and sp.wall_crossings(m) == 0
    np.testing.assert_allclose(m[0], raw[0])


def _write(tmp_path, obj, name="plan.json"):
    p = tmp_path / name
    p.write_text(obj if isinstance(obj, str) else json.dumps(obj, indent=1), encoding="utf-8")
    return p


def test_plan_file_vector_and_raster_agree(tmp_path):
    vec = {"format": "pocketnav-plan", "version": 1, "cell_m": 0.25,
           "floors": [{"floor": 0, "outline": L_OUTLINE, "walls": []}]}
    a = read_plan(_write(tmp_path, vec))
    # the same L as a 10 px/m image, y up = row down, placed by two tie points
    img = np.zeros((200, 200), np.uint8)
    yy, xx = np.mgrid[0:200, 0:200]
    X, Y = (xx + 0.5) / 10, 20 - (yy + 0.5) / 10
    img[((X > 0.25) & (X < 19.75) & (Y > 0.25) & (Y < 2.75))
        | ((X > 0.25) & (X < 2.75) & (Y > 0.25) & (Y < 19.75))] = 255
    (tmp_path / "l.pgm").write_bytes(b"P5\n# an L\n200 200\n255\n" + img.tobytes())
    ras = {"format": "pocketnav-plan", "version": 1, "cell_m": 0.25,
           "floors": [{"floor": 0, "raster": {"file": "l.pgm", "walkable_from": 0.5,
                                              "tie_points": [[-0.5, 199.5, 0, 0],
                                                             [199.5, -0.5, 20, 20]]}}]}
    b = read_plan(_write(tmp_path, ras, "r.json"))
    assert b.source == "plan-raster"
    assert abs(a.area_m2() - b.area_m2()) < 0.06 * a.area_m2()
    pts = np.array([[1.5, 10.0], [15.0, 1.5], [10.0, 10.0]])
    assert a.is_free(pts).tolist() == b.is_free(pts).tolist() == [True, True, False]


@pytest.mark.parametrize("text, expect", [
    ('{"format": "pocketnav-plan", "version": 1,\n "floors": [}', "plan.json:2: not valid JSON"),
    ('{"format": "other"}', "format"),
    ('{"format": "pocketnav-plan", "version": 2, "floors": []}', "version 2"),
    ('{"format": "pocketnav-plan", "version": 1, "floors": [{"outline": [[0, 0], [1, 1]]}]}',
     "floors[0].outline: expected at least 3"),
    ('{"format": "pocketnav-plan", "version": 1, "floors": [{"outline": [[0,0],[5,0],[5,5]], '
     '"walls": [[[1, "a"], [2, 2]]]}]}', "floors[0].walls[0]"),
    ('{"format": "pocketnav-plan", "version": 1, "floors": [{"raster": {"file": "x.pgm", '
     '"tie_points": [[0, 0, 0, 0]]}}]}', "x.pgm: cannot read"),
    ('{"format": "pocketnav-plan", "version": 1, "floors": [{"outline": [[0,0],[5,0],[5,5]]}], '
     '"connectors": [{"kind": "stairs", "x_m": 1, "y_m": 1, "radius_m": 1, "floors": [0, 3]}]}',
     "connectors[0].floors"),
])
def test_corrupt_plan_file_gives_a_clear_error(tmp_path, text, expect):
    p = _write(tmp_path, text)
    with pytest.raises(InputError) as e:
        read_plan(p)
    assert expect in str(e.value)


def test_truncated_raster_and_bad_tie_points(tmp_path):
    (tmp_path / "t.pgm").write_bytes(b"P5\n10 10\n255\n" + bytes(50))
    plan = {"format": "pocketnav-plan", "version": 1, "floors": [{"raster": {
        "file": "t.pgm", "tie_points": [[0, 0, 0, 0], [9, 9, 9, 9]]}}]}
    with pytest.raises(InputError, match="t.pgm: PGM: expected 100 pixels"):
        read_plan(_write(tmp_path, plan))
    (tmp_path / "t.pgm").write_bytes(b"P5\n10 10\n255\n" + bytes(100))
    plan["floors"][0]["raster"]["tie_points"] = [[0, 0, 0, 0], [0, 0, 5, 5]]
    with pytest.raises(InputError, match="tie points must differ"):
        read_plan(_write(tmp_path, plan))


def _corridor_grid():
    """Three east-west and three north-south 3 m corridors of a 60 m x 40 m floor (centre lines)."""
    ys, xs = (5.0, 20.0, 35.0), (5.0, 30.0, 55.0)
    lines = [((5.0, y), (55.0, y)) for y in ys] + [((x, 5.0), (x, 35.0)) for x in xs]
    return lines, ys, xs


def test_survey_walks_cover_the_corridors():
    rng = np.random.default_rng(7)
    lines, ys, xs = _corridor_grid()
    walked, chords, segs = [], [], []
    for (ax, ay), (bx, by) in lines:  # each corridor walked in stretches between crossings
        knots = np.linspace(0, 1, 3)
        for u0, u1 in zip(knots[:-1], knots[1:], strict=True):
            a = np.array([ax + u0 * (bx - ax), ay + u0 * (by - ay)])
            b = np.array([ax + u1 * (bx - ax), ay + u1 * (by - ay)])
            s = np.linspace(0, 1, 60)[:, None]
            d = (b - a) / np.hypot(*(b - a))
            # from landmark to landmark (on the centre line) a walker uses the corridor's width
            # less a shoulder's clearance from the walls (1 m of the 1.5 m half-width)
            side = rng.uniform(-1.0, 1.0)
            lat = side * np.sin(np.pi * s[:, 0]) + rng.normal(0, 0.05, len(s))
            pts = a + s * (b - a) + lat[:, None] * np.array([-d[1], d[0]])
            rel = pts - pts[0] + rng.normal(0, 0.05, pts.shape)  # dead reckoning from the start
            walked.append(fitted_stretch(rel @ np.array([[np.cos(0.1), np.sin(0.1)],
                                                         [-np.sin(0.1), np.cos(0.1)]]) * 1.1,
                                         a, b))
            chords.append((a, b))
            ln = float(np.hypot(*(b - a)))
            segs.append([a[0], a[1], d[0], d[1], ln])
    width = learn_width(walked, chords)
    assert 2.0 < width < 4.5, width
    sp = from_corridors(np.array(segs), np.zeros(len(segs), np.int64), width)
    # the true corridors: 3 m wide strips along the centre lines
    c = sp.cell_m
    ny, nx = sp.free.shape[1:]
    X, Y = np.meshgrid(sp.origin_m[0] + (np.arange(nx) + 0.5) * c,
                       sp.origin_m[1] + (np.arange(ny) + 0.5) * c)
    true = np.zeros((ny, nx), bool)
    for y in ys:
        true |= (np.abs(Y - y) <= 1.5) & (X >= 3.5) & (X <= 56.5)
    for x in xs:
        true |= (np.abs(X - x) <= 1.5) & (Y >= 3.5) & (Y <= 36.5)
    learnt = sp.free[0] > 0
    overlap = (learnt & true).sum() / true.sum()
    assert overlap >= 0.9, overlap
    assert (learnt & ~true).sum() < 0.3 * true.sum()  # and not the whole floor
