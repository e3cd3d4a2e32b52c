"""Geometry (DESIGN §6): the separating-axis test pinned to shapely, and polyline projection/interpolation
(one implementation, :class:`PathTable`, behind the controllers, the route and the experts)."""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from rogctl.core.geometry import (
    PathTable,
    arc_length,
    segment_at,
    as_complex,
    box_corners,
    boxes_overlap,
    interpolate_path,
    obb_apart,
    pchip_resample,
    project_on_path,
    resample_path,
    separating_axis_overlap,
)

# ------------------------------------------------------------------------------- separating axes


def random_boxes(rng, n):
    return np.column_stack([rng.uniform(-6, 6, (n, 2)), rng.uniform(0.3, 9, (n, 2)), rng.uniform(-np.pi, np.pi, n)])


def test_separating_axis_agrees_with_shapely_on_random_boxes():
    rng = np.random.default_rng(42)
    a, b = random_boxes(rng, 4000), random_boxes(rng, 4000)
    ours = boxes_overlap(a, b)
    theirs = shapely.intersects(shapely.polygons(box_corners(a)), shapely.polygons(box_corners(b)))
    assert 0.1 < ours.mean() < 0.9  # both outcomes are well represented
    np.testing.assert_array_equal(ours, theirs)
    np.testing.assert_array_equal(separating_axis_overlap(a, b), theirs)  # without the radius pre-filter


@settings(max_examples=200, deadline=None)
@given(
    st.floats(-8, 8), st.floats(-8, 8), st.floats(0.2, 8), st.floats(0.2, 8), st.floats(-4, 4),
    st.floats(0.2, 8), st.floats(0.2, 8), st.floats(-4, 4),
)
def test_separating_axis_agrees_with_shapely(x, y, la, wa, ya, lb, wb, yb):
    a, b = np.array([0.0, 0.0, la, wa, ya]), np.array([x, y, lb, wb, yb])
    pa, pb = shapely.Polygon(box_corners(a)), shapely.Polygon(box_corners(b))
    if pa.distance(pb) < 1e-7 and not pa.intersects(pb) or 0 < pa.intersection(pb).area < 1e-9:
        return  # grazing contact: a matter of rounding either way
    assert bool(boxes_overlap(a, b)) == pa.intersects(pb)


@pytest.mark.parametrize("size", [1.0, 4.25, 7.3])
def test_boxes_touching_corner_to_corner_overlap(size):
    """Their half-diagonals sum to exactly the centre distance: the radius pre-filter must keep them."""
    a = np.array([0.0, 0.0, size, size, 0.0])
    b = np.array([size, size, size, size, 0.0])
    assert shapely.Polygon(box_corners(a)).intersects(shapely.Polygon(box_corners(b)))
    assert bool(boxes_overlap(a, b))


def test_precomputed_trig_form_equals_boxes_overlap():
    """collision_table's call: ego cosines/sines per (candidate, frame), scalar half-extents."""
    rng = np.random.default_rng(7)
    B, K, L, W = 6, 3000, 4.9, 2.1
    pose = np.column_stack([rng.uniform(-6, 6, (B * K, 2)), rng.uniform(-np.pi, np.pi, B * K)]).reshape(B, K, 3)
    boxes = random_boxes(rng, K)
    hit = ~obb_apart(
        boxes[:, 0] - pose[..., 0], boxes[:, 1] - pose[..., 1], np.cos(pose[..., 2]), np.sin(pose[..., 2]), 0.5 * L, 0.5 * W,
        np.cos(boxes[:, 4]), np.sin(boxes[:, 4]), 0.5 * boxes[:, 2], 0.5 * boxes[:, 3],
    )  # fmt: skip
    ego = np.concatenate([pose[..., :2], np.full((B, K, 1), L), np.full((B, K, 1), W), pose[..., 2:]], -1)
    np.testing.assert_array_equal(hit, boxes_overlap(ego, boxes[None]))
    assert 0.1 < hit.mean() < 0.9
    # the rollout's collision loop calls the same compiled test on one pair at a time
    for b, k in zip(rng.integers(0, B, 300), rng.integers(0, K, 300)):
        p, q = pose[b, k], boxes[k]
        one = obb_apart(float(q[0] - p[0]), float(q[1] - p[1]), np.cos(p[2]), np.sin(p[2]), 0.5 * L, 0.5 * W,
                        np.cos(q[4]), np.sin(q[4]), 0.5 * q[2], 0.5 * q[3])  # fmt: skip
        assert (not one) == hit[b, k]


@pytest.mark.parametrize("shape", [(), (0,), (5,), (3, 4)])
def test_boxes_overlap_keeps_batch_shape(shape):
    rng = np.random.default_rng(1)
    a = random_boxes(rng, int(np.prod(shape))).reshape(shape + (5,))
    assert boxes_overlap(a, a).shape == shape and boxes_overlap(a, a).all()


# ------------------------------------------------------------------------------------- polylines


def wiggly_paths(rng, n, points=300, spacing=0.1):
    """Smooth random polylines ``(n, points, 2)`` with roughly ``spacing`` [m] between points."""
    heading = np.cumsum(rng.normal(0.0, 0.02, (n, points - 1)), axis=1) + rng.uniform(-np.pi, np.pi, (n, 1))
    steps = spacing * rng.uniform(0.7, 1.3, (n, points - 1, 1)) * np.stack([np.cos(heading), np.sin(heading)], -1)
    return np.concatenate([np.zeros((n, 1, 2)), np.cumsum(steps, axis=1)], axis=1) + rng.uniform(-50, 50, (n, 1, 2))


def test_projection_agrees_with_shapely():
    rng = np.random.default_rng(3)
    paths = wiggly_paths(rng, 40)
    points = paths[:, 150] + rng.normal(0.0, 1.5, (40, 2))
    s, d, seg = project_on_path(paths, points)
    lines = shapely.linestrings(paths)
    np.testing.assert_allclose(s, shapely.line_locate_point(lines, shapely.points(points)), atol=1e-9)
    np.testing.assert_allclose(np.abs(d), shapely.distance(lines, shapely.points(points)), atol=1e-9)
    cum = arc_length(paths)
    rows = np.arange(40)
    assert np.all((cum[rows, seg] <= s + 1e-9) & (s <= cum[rows, seg + 1] + 1e-9))


def test_lateral_offset_is_signed_distance_to_closest_segment():
    path = np.array([[[0.0, 0.0], [10.0, 0.0], [20.0, 0.0]]])
    cases = {  # point: (s, d)
        (5.0, 2.0): (5.0, 2.0),  # left of the path: positive
        (15.0, -3.0): (15.0, -3.0),  # right: negative
        (25.0, 4.0): (20.0, np.hypot(5.0, 4.0)),  # beyond the end: the distance to the end point
        (25.0, -4.0): (20.0, -np.hypot(5.0, 4.0)),
    }
    for (x, y), (s_exp, d_exp) in cases.items():
        s, d, _ = project_on_path(path, np.array([[x, y]]))
        assert s[0] == pytest.approx(s_exp) and d[0] == pytest.approx(d_exp), (x, y)


@pytest.mark.parametrize("point,s_exp,d_exp", [((15.0, 0.0), 10.0, 5.0), ((-3.0, 0.0), 0.0, 3.0)])
def test_point_on_the_lines_extension_keeps_its_distance(point, s_exp, d_exp):
    """Beyond either end, straight ahead on the line: neither side, so it counts as left (it used to get 0)."""
    s, d, seg = project_on_path(np.array([[[0.0, 0.0], [5.0, 0.0], [10.0, 0.0]]]), np.array([point]))
    assert s[0] == pytest.approx(s_exp) and d[0] == pytest.approx(d_exp)
    assert seg[0] == (1 if s_exp > 0 else 0)


def test_route_project_reports_a_point_past_the_route_end_as_off_route():
    from rogctl.core.sim import networks
    from rogctl.core.sim.route import RouteLeg, build_route

    net, _ = networks.straight_road(2, 300.0, 4.0, 15.0)
    route = build_route(net, [RouteLeg(("a", "b", 0), 50.0, 150.0)])
    end, heading = route.points[-1], route.heading[-1]
    ahead = end + 30.0 * np.array([np.cos(heading), np.sin(heading)])
    s, lateral = route.project(ahead, route.length_m - 5.0)
    assert s == pytest.approx(route.length_m) and lateral == pytest.approx(30.0, abs=1e-6)
    on_route = route.points[len(route.points) // 2] + 1.5 * np.array([-np.sin(route.heading[0]), np.cos(route.heading[0])])
    s, lateral = route.project(on_route, route.length_m / 2)
    assert s == pytest.approx(route.s[len(route.points) // 2], abs=1e-6) and lateral == pytest.approx(1.5, abs=1e-6)


def test_route_lane_heading_follows_the_lanes_through_a_lane_change_and_a_turn():
    """Through a lane change the centerline cuts across the lanes, its lane heading stays the lanes'
    direction; elsewhere — a junction's left turn too — the two are the same."""
    from rogctl.core.sim import networks
    from rogctl.core.sim.route import RouteLeg, build_route

    net, _ = networks.straight_road(2, 300.0, 4.0, 15.0)
    route = build_route(net, [RouteLeg(("a", "b", 1), 50.0, 100.0), RouteLeg(("a", "b", 0), 130.0, 200.0)])
    assert route.lane_heading.shape == route.heading.shape
    np.testing.assert_allclose(route.lane_heading, 0.0, atol=1e-9)  # the road runs along +x
    assert np.abs(route.heading[route.lane_change]).max() > 0.15  # the lane change slants by ~atan(4 / 30 · π / 2)
    net, _ = networks.intersection()
    legs = [RouteLeg(lane, 0.0, net.get_lane(lane).length) for lane in [("o0", "ir0", 0), ("ir0", "il1", 0), ("il1", "o1", 0)]]
    route = build_route(net, legs)
    turn = np.angle(np.exp(1j * (route.heading - route.lane_heading)))
    assert np.ptp(np.unwrap(route.heading)) > 1.0 and np.abs(turn[1:-1]).max() < 0.02


@lru_cache(maxsize=1)
def _straight_route():
    from rogctl.core.sim import networks
    from rogctl.core.sim.route import RouteLeg, build_route

    net, _ = networks.straight_road(1, 300.0, 4.0, 15.0)
    return build_route(net, [RouteLeg(("a", "b", 0), 50.0, 150.0)])


@given(s=st.floats(-50.0, 250.0) | st.sampled_from([0.05, 0.15, 0.25, 99.95]))
@settings(max_examples=200, deadline=None)
def test_route_index_of_a_number_equals_the_array_lookup(s):
    """Route.index_at's one-number path (plain Python) gives the index its array path gives, halves and
    the clipping at both ends included."""
    route = _straight_route()
    one, array = route.index_at(s), route.index_at(np.array([s, s]))
    assert type(one) is int and one == array[0] == array[1]
    assert route.index_at(np.float64(s)) == one


def test_windowed_search_follows_the_global_one():
    """A point walking along each path: the hinted, sliding search equals the global search."""
    rng = np.random.default_rng(5)
    paths = wiggly_paths(rng, 12, points=400)
    table = PathTable(paths)
    _, hint = table.project(as_complex(paths[:, 5]))
    for k in range(10, 390, 7):  # jumps of 7 points: the window has to slide
        z = as_complex(paths[:, k] + rng.normal(0.0, 0.8, (12, 2)))
        s_glob, seg_glob = table.project(z)
        s_win, hint = table.project(z, hint)
        np.testing.assert_array_equal(hint, seg_glob)
        np.testing.assert_array_equal(s_win, s_glob)


def test_interpolation_extends_the_end_segments():
    path = np.array([[[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]]])
    s = np.array([[-2.0, 0.0, 5.0, 10.0, 15.0, 20.0, 23.0]])
    expected = [[-2.0, 0.0], [0.0, 0.0], [5.0, 0.0], [10.0, 0.0], [10.0, 5.0], [10.0, 10.0], [10.0, 13.0]]
    np.testing.assert_allclose(interpolate_path(path, s)[0], expected, atol=1e-12)


def test_path_table_queries_share_paths():
    """Queries on shared paths (rows) answer like one table per query."""
    rng = np.random.default_rng(8)
    paths = wiggly_paths(rng, 3)
    rows = np.array([2, 0, 0, 1, 2])
    z = as_complex(paths[rows, 100] + rng.normal(0.0, 0.5, (5, 2)))
    s = np.array([3.0, 7.5, 29.0, 31.0, 12.0])
    shared = PathTable(paths, rows=rows)
    own = PathTable(paths[rows])
    np.testing.assert_array_equal(shared.project(z)[0], own.project(z)[0])
    np.testing.assert_array_equal(shared.point_at(s), own.point_at(s))


def test_a_table_for_other_rows_answers_like_a_new_one():
    """``for_rows``: the same paths queried on other rows."""
    rng = np.random.default_rng(9)
    paths = wiggly_paths(rng, 3)
    base = PathTable(paths)
    rows = np.array([2, 0, 0, 1])
    other, fresh = base.for_rows(rows), PathTable(paths, rows=rows)
    z = as_complex(paths[rows, 150] + rng.normal(0.0, 0.5, (4, 2)))
    s = np.array([3.0, -5.0, 7.5, 45.0])  # before a start and past an end too
    for got, want in [(other.project(z), fresh.project(z)), ((other.point_at(s),), (fresh.point_at(s),))]:
        for g, w in zip(got, want):
            np.testing.assert_array_equal(g, w)
    np.testing.assert_array_equal(base.rows, np.arange(3))  # the base keeps its own queries


@settings(max_examples=60, deadline=None)
@given(st.lists(st.integers(1, 4), max_size=2), st.integers(1, 40), st.floats(1e-3, 1e4), st.booleans(), st.integers(0, 2**32 - 1))
def test_arc_length_is_the_running_sum_of_segment_lengths_bit_for_bit(lead, P, scale, strided, seed):
    """The compiled arc length equals numpy's ``cumsum(sqrt(dx·dx + dy·dy))`` exactly, for any leading
    shape, one-point polylines and strided input included."""
    rng = np.random.default_rng(seed)
    paths = rng.normal(size=(*lead, 2 * P if strided else P, 2)).cumsum(-2) * scale
    if strided:
        paths = paths[..., ::2, :]
    d = np.diff(paths, axis=-2)
    expected = np.concatenate([np.zeros((*lead, 1)), np.cumsum(np.sqrt(d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1]), axis=-1)], axis=-1)
    cum = arc_length(paths)
    assert cum.shape == paths.shape[:-1]
    np.testing.assert_array_equal(cum, expected)


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 4), st.integers(2, 20), st.floats(0.5, 30.0), st.integers(0, 2**32 - 1))
def test_arc_length_lookups_land_on_the_segment_holding_them(G, P, reach, seed):
    """Every arc length lands on the segment holding it — before the start and past the end, on the end
    segment extended straight —, whatever the query's path."""
    rng = np.random.default_rng(seed)
    paths = wiggly_paths(rng, G, points=P, spacing=1.0)
    rows = rng.integers(0, G, 16)
    table = PathTable(paths, rows=rows)
    cum = arc_length(paths)
    s = rng.uniform(-reach, cum[rows, -1] + reach)
    j = np.clip(np.array([np.searchsorted(cum[r], v, side="right") - 1 for r, v in zip(rows, s)]), 0, P - 2)
    np.testing.assert_array_equal([segment_at(cum[r], v) for r, v in zip(rows, s)], j)
    lo = rng.integers(0, j + 1)  # a bisection from a segment at or before the answer gives the same
    np.testing.assert_array_equal([segment_at(cum[r], v, int(k)) for r, v, k in zip(rows, s, lo)], j)
    a, b = paths[rows, j], paths[rows, j + 1]
    u = ((s - cum[rows, j]) / (cum[rows, j + 1] - cum[rows, j]))[:, None]
    np.testing.assert_allclose(table.point_at(s), as_complex(a + u * (b - a)), atol=1e-9)


@pytest.mark.parametrize("batch", [0, 1, 4])
def test_polyline_functions_keep_batch_shape(batch):
    paths = wiggly_paths(np.random.default_rng(2), batch)
    s, d, seg = project_on_path(paths, np.zeros((batch, 2)))
    assert s.shape == d.shape == seg.shape == (batch,)
    assert interpolate_path(paths, np.ones((batch, 3))).shape == (batch, 3, 2)


@pytest.mark.parametrize("hint", [-1, 0, 1, 3, 9, 10, 15, 18])
def test_an_exact_tie_goes_to_the_earlier_segment_whatever_the_search_starts_from(hint):
    """(10, 1) is exactly 1 m from segments 9 and 10 of a straight path (their shared vertex); (0, 1)
    exactly √0.5 m from both arms of a V. Whole-path and hinted searches (sliding either way) take
    the earlier segment."""
    from rogctl.core.geometry import closest_on_path

    line = np.stack([np.arange(20.0), np.zeros(20)], axis=1)
    s, seg = closest_on_path(10.0, 1.0, line, arc_length(line), hint)
    assert (seg, s) == (9, 10.0)
    v = np.array([[-1.0, 1.0], [0.0, 0.0], [1.0, 1.0]])
    s, seg = closest_on_path(0.0, 1.0, v, arc_length(v), min(hint, 1))
    assert seg == 0 and s == pytest.approx(0.5 * np.sqrt(2.0), abs=1e-15)


@settings(max_examples=80, deadline=None)
@given(st.integers(2, 30), st.integers(0, 2**32 - 1))
def test_global_search_is_the_brute_force_closest_segment(P, seed):
    """The whole-path search returns the closest segment by brute force — ties to the earlier one, never
    a zero-length segment — and the arc length of the foot point on it."""
    rng = np.random.default_rng(seed)
    path = np.cumsum(rng.normal(0.0, 1.0, (P, 2)), axis=0)
    path[rng.integers(0, P)] = path[max(0, rng.integers(0, P) - 1)]  # a repeated point somewhere
    z = rng.normal(path.mean(0), 2.0, (8, 2))
    s, seg = PathTable(path[None], rows=np.zeros(8, dtype=np.int64)).project(as_complex(z))
    a, ab = path[:-1], np.diff(path, axis=0)
    len2 = (ab**2).sum(1)
    t = np.clip(((z[:, None] - a) * ab).sum(-1) / np.maximum(len2, 1e-300), 0.0, 1.0)
    d2 = (((z[:, None] - a - t[..., None] * ab)) ** 2).sum(-1)
    d2[:, ~(len2 > 0.0)] = np.inf
    if np.isinf(d2).all():
        return
    best = d2.min(1)
    np.testing.assert_allclose(d2[np.arange(8), seg], best, rtol=1e-12, atol=1e-12)
    assert all(len2[seg] > 0.0)
    cum = arc_length(path)
    np.testing.assert_allclose(s, cum[seg] + t[np.arange(8), seg] * np.sqrt(len2[seg]), atol=1e-9)


# ------------------------------------------------------------------------------------ PCHIP resampling


def _scipy_pchip_resample(points, spacing):
    """The student path as scipy draws it: ``PchipInterpolator`` over the de-duplicated points' arc lengths."""
    from scipy.interpolate import PchipInterpolator

    points = np.asarray(points, dtype=np.float64)
    points = points[np.concatenate([[True], np.linalg.norm(np.diff(points, axis=0), axis=-1) > 1e-6])]
    if len(points) < 2:
        return np.repeat(points[:1], 2, axis=0)
    cum = arc_length(points)
    return resample_path(PchipInterpolator(cum, points, axis=0)(np.linspace(0.0, cum[-1], max(2, int(cum[-1] / 0.05) + 2))), spacing)


@settings(max_examples=300, deadline=None)
@given(st.integers(0, 12), st.sampled_from(["scatter", "forward", "stops", "grid"]), st.floats(0.05, 0.5), st.integers(0, 2**32 - 1))
def test_pchip_resample_is_scipys_pchip_curve_bit_for_bit(n, shape, spacing, seed):
    """The student's path smoothing makes scipy's PCHIP arithmetic itself (knot slopes, end slopes,
    Hermite coefficients, the interval rule): random plans — zig-zags, forward paths, repeated points
    (a stopped plan), points on a 0.1 m grid (exact ties and zero secants) — give scipy's numbers."""
    rng = np.random.default_rng(seed)
    if shape == "scatter":
        pts = rng.normal(size=(n, 2)) * rng.uniform(0.1, 20.0)
    elif shape == "forward":
        pts = np.cumsum(rng.uniform(0.0, 3.0, (n, 2)), axis=0)
    elif shape == "stops":
        pts = np.cumsum(rng.uniform(-1.0, 3.0, (n, 2)) * (rng.random((n, 1)) < 0.6), axis=0)
    else:
        pts = np.round(np.cumsum(rng.uniform(-2.0, 3.0, (n, 2)), axis=0), 1)
    pts = np.vstack([np.zeros((1, 2)), pts])  # the ego first, as the student prepends it
    ours, theirs = pchip_resample(pts, spacing), _scipy_pchip_resample(pts, spacing)
    np.testing.assert_array_equal(ours, theirs)


def test_pchip_resample_keeps_the_points_and_a_monotone_plan_monotone():
    """Through every waypoint (to within the spacing: the samples stop short of the end), at the given
    spacing, and no overshoot on a plan that only moves forward and left (PCHIP's reason to be: a cubic
    spline would swing past a sharp turn)."""
    pts = np.array([[0.0, 0.0], [2.0, 0.0], [4.0, 0.0], [6.0, 0.1], [7.0, 3.0], [7.2, 6.0], [7.3, 9.0]])
    path = pchip_resample(pts, 0.1)
    seg = np.linalg.norm(np.diff(path, axis=0), axis=-1)
    assert np.all(seg < 0.1 + 1e-9) and np.median(seg) > 0.099
    assert np.all(np.diff(path[:, 0]) >= -1e-12) and np.all(np.diff(path[:, 1]) >= -1e-12)
    assert path[:, 0].max() <= 7.3 + 1e-9 and path[:, 1].min() >= -1e-12
    assert np.min(np.linalg.norm(path[:, None] - pts[None], axis=-1), axis=0).max() < 0.1


def test_pchip_resample_refuses_non_finite_waypoints():
    with pytest.raises(ValueError, match="finite"):
        pchip_resample(np.array([[0.0, 0.0], [1.0, 0.2], [np.inf, 3.0], [4.0, 5.0]]))
