import numpy as np
import pytest

from sumo_svo import geometry as g


def test_wrap_angle_range():
    a = g.wrap_angle(np.array([0.0, np.pi, -np.pi, 3 * np.pi, -2.5 * np.pi]))
    assert np.all(a >= -np.pi) and np.all(a < np.pi)
    assert a[3] == pytest.approx(-np.pi)
    assert a[4] == pytest.approx(-0.5 * np.pi)


def test_to_frame_rotates_and_translates():
    # A point 1 m north of an ego at (2, 3) heading north lies 1 m straight ahead.
    p = g.to_frame(np.array([[[2.0, 4.0]]]), np.array([[2.0, 3.0]]), np.array([np.pi / 2]))
    assert p[0, 0] == pytest.approx([1.0, 0.0], abs=1e-12)


def test_resample_and_split_polyline():
    line = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 5.0]])
    pts = g.resample_polyline(line, 2.0)
    assert pts[0] == pytest.approx([0, 0]) and pts[-1] == pytest.approx([10, 5])
    assert np.diff(pts, axis=0).__abs__().sum(1).max() <= 2.0 + 1e-9
    pieces = g.split_polyline(pts, 4)
    assert all(len(p) <= 4 for p in pieces)
    for a, b in zip(pieces[:-1], pieces[1:]):  # consecutive pieces share their end points
        assert a[-1] == pytest.approx(b[0])
    assert sum(len(p) - 1 for p in pieces) == len(pts) - 1


def test_offset_polyline_keeps_distance_at_a_right_angle():
    line = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]])
    left = g.offset_polyline(line, 1.0)
    assert left[0] == pytest.approx([0.0, 1.0])
    assert left[1] == pytest.approx([9.0, 1.0])  # the mitre point of a left turn
    assert left[2] == pytest.approx([9.0, 10.0])


def test_point_segment_distance_sign_and_clamp():
    d, t, lat = g.point_segment_distance(np.array([[5.0, 2.0], [12.0, 0.0], [5.0, -3.0]]), np.array([0.0, 0.0]), np.array([10.0, 0.0]))
    assert d == pytest.approx([2.0, 2.0, 3.0])
    assert t == pytest.approx([0.5, 1.0, 0.5])
    assert lat[0] > 0 > lat[2]


def test_project_on_polylines_arc_length():
    poly = np.array([[[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]]])
    cum = np.array([[0.0, 10.0, 20.0]])
    valid = np.array([[True, True]])
    lat, s, h = g.project_on_polylines(np.array([[11.0, 4.0]]), poly, cum, valid)
    assert lat[0] == pytest.approx(1.0) and s[0] == pytest.approx(14.0) and h[0] == pytest.approx(np.pi / 2)
    lat2, s2, _ = g.project_on_polylines(np.array([[[3.0, -1.0], [10.0, 20.0]]]), poly, cum, valid)
    assert lat2[0] == pytest.approx([1.0, 10.0]) and s2[0] == pytest.approx([3.0, 20.0])


def test_interpolate_polylines_clamps():
    poly = np.array([[[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]]] * 2)
    cum = np.array([[0.0, 10.0, 20.0]] * 2)
    p = g.interpolate_polylines(poly, cum, np.array([15.0, 99.0]))
    assert p == pytest.approx(np.array([[10.0, 5.0], [10.0, 10.0]]))


def box(x, y, h, length=4.2, width=2.0):
    return g.box_corners(np.array([[x, y]]), np.array([h]), length, width)


@pytest.mark.parametrize(
    "other, expected",
    [
        ((3.0, 0.0, 0.0), True),  # rear-ends: 1.2 m overlap
        ((4.3, 0.0, 0.0), False),  # 0.1 m gap
        ((0.0, 1.9, 0.0), True),  # side by side, bodies overlap by 0.1 m
        ((0.0, 2.1, 0.0), False),
        ((3.3, 2.3, np.pi / 4), True),  # rotated corner poking into the side
        ((3.9, 2.9, np.pi / 4), False),  # separated only along the rotated box's axis
    ],
)
def test_box_pairs_overlap(other, expected):
    assert bool(g.box_pairs_overlap(box(0.0, 0.0, 0.0), box(*other))[0]) is expected


def test_box_corners_of_heading_north():
    c = box(0.0, 0.0, np.pi / 2)[0]
    assert c[:, 1].max() == pytest.approx(2.1) and c[:, 0].max() == pytest.approx(1.0)


def test_box_overlap_agrees_with_polygon_intersection():
    from matplotlib.path import Path

    rng = np.random.default_rng(0)
    a = box(0.0, 0.0, 0.0)[0]
    for _ in range(400):
        p, h = rng.uniform(-5, 5, 2), rng.uniform(-np.pi, np.pi)
        b = box(p[0], p[1], h)[0]
        ref = Path(np.vstack([a, a[:1]])).intersects_path(Path(np.vstack([b, b[:1]])), filled=True)
        assert bool(g.box_pairs_overlap(a[None], b[None])[0]) == ref
