"""The compiled kernels agree with the batched numpy definitions in `geometry` (the reference)."""
import numpy as np
import pytest

from sumo_svo import geometry, kernels
from sumo_svo.config import EventConfig, VehicleConfig
from sumo_svo.scenario import load_scenario

VEH, EV = VehicleConfig(), EventConfig()


def poses_near_the_road(scenario, n, seed):
    rng = np.random.default_rng(seed)
    pts = np.concatenate([r.points for r in scenario.routes])
    xy = pts[rng.integers(0, len(pts), n)] + rng.normal(0, 3.0, (n, 2))
    return np.c_[xy, rng.uniform(-np.pi, np.pi, n), rng.uniform(0, 6, n)]


@pytest.mark.sumo
@pytest.mark.parametrize("name", ["bottleneck", "merge"])
def test_route_projection_matches_geometry(name):
    sc = load_scenario(name)
    poses = poses_near_the_road(sc, 300, 1)
    route = np.random.default_rng(2).integers(0, len(sc.routes), 300)
    pts, cum, valid, _ = sc.route_arrays
    lat, prog = kernels.project_rows(poses[:, :2], route, pts, cum, valid)
    ref_lat, ref_prog, _ = geometry.project_on_polylines(poses[:, :2], pts[route], cum[route], valid[route])
    np.testing.assert_allclose(lat, ref_lat, atol=1e-9)
    np.testing.assert_allclose(prog, ref_prog, atol=1e-9)


@pytest.mark.sumo
@pytest.mark.parametrize("name", ["bottleneck", "merge"])
def test_nearest_lane_heading_matches_geometry(name):
    sc = load_scenario(name)
    xy = poses_near_the_road(sc, 300, 3)[:, :2]
    dist, _, _ = geometry.point_segment_distance(xy[:, None, :], sc.lane_seg_a[None], sc.lane_seg_b[None])
    ref = sc.lane_seg_heading[np.argmin(dist, axis=1)]
    got = kernels.nearest_segment_heading(xy, sc.lane_seg_a, sc.lane_seg_b, sc.lane_seg_heading)
    np.testing.assert_array_equal(got, ref)


@pytest.mark.sumo
def test_box_inside_matches_the_raster_lookup_of_the_box_points():
    sc = load_scenario("merge")
    poses = poses_near_the_road(sc, 500, 4)
    L, W = VEH.length * EV.offroad_box_scale, VEH.width * EV.offroad_box_scale
    ref = sc.drivable.lookup(geometry.box_edge_points(poses[:, :2], poses[:, 2], L, W)).all(axis=1)
    r = sc.drivable
    got = kernels.box_inside(r.mask, r.x0, r.y0, r.res, poses[:, :2], poses[:, 2], L / 2, W / 2)
    assert 0.1 < ref.mean() < 0.9  # both outcomes are exercised
    np.testing.assert_array_equal(got, ref)


def test_box_collisions_match_the_pairwise_separating_axis_test():
    rng = np.random.default_rng(5)
    for trial in range(20):
        n, nb = int(rng.integers(1, 25)), int(rng.integers(0, 6))
        poses = np.c_[rng.uniform(0, 25, (n, 2)), rng.uniform(-np.pi, np.pi, n)]
        bg = np.c_[rng.uniform(0, 25, (nb, 2)), rng.uniform(-np.pi, np.pi, nb)]
        boxes = geometry.box_corners(poses[:, :2], poses[:, 2], VEH.length, VEH.width)
        bg_boxes = geometry.box_corners(bg[:, :2], bg[:, 2], VEH.length, VEH.width)
        ref = np.zeros(n, dtype=bool)
        for i in range(n):
            others = np.concatenate([np.delete(boxes, i, axis=0), bg_boxes])
            if len(others):
                ref[i] = geometry.box_pairs_overlap(np.repeat(boxes[i : i + 1], len(others), 0), others).any()
        got = kernels.box_collisions(poses, bg.reshape(-1, 3), VEH.length, VEH.width)
        np.testing.assert_array_equal(got, ref, err_msg=f"trial {trial}")


def test_nearest_vehicles_is_a_stable_sort_by_distance_within_range():
    rng = np.random.default_rng(6)
    cur = rng.uniform(0, 80, (30, 2))
    cur[7] = cur[3]  # a tie: the lower index comes first
    present = rng.random(30) < 0.8
    rows = np.array([0, 3, 11, 25])
    got = kernels.nearest_vehicles(cur, present, cur[rows], rows, 50.0, 16)
    for i, r in enumerate(rows):
        d = np.linalg.norm(cur - cur[r], axis=1)
        d[~present | (d > 50.0)] = np.inf
        d[r] = np.inf
        order = np.argsort(d, kind="stable")[:16]
        np.testing.assert_array_equal(got[i], np.where(d[order] < np.inf, order, -1))


def test_vehicle_tokens_match_the_frame_transform():
    rng = np.random.default_rng(7)
    U, H, V, N = 12, 10, 6, 9
    poses = np.c_[rng.uniform(0, 150, (U * H, 2)), rng.uniform(-np.pi, np.pi, U * H), rng.uniform(0, 14, U * H)].reshape(U, H, 4)
    valid = rng.random((U, H)) < 0.8
    slots = rng.integers(-1, U, (4, V))
    ego = poses[slots[:, 0].clip(0), -1]
    svo = rng.random(U)
    tokens, mask = kernels.vehicle_tokens(poses, valid, slots, ego, svo, N, 50.0, 2.0, 6.0)
    safe = slots.clip(0)
    hist = poses[safe]
    ref_mask = valid[safe] & (slots >= 0)[..., None]
    np.testing.assert_array_equal(mask, ref_mask)
    m = ref_mask
    xy = geometry.to_frame_scaled(hist[..., :2], ego[:, :2], ego[:, 2], 50.0, 2.0)
    np.testing.assert_allclose(tokens[..., :2][m], xy[m], atol=1e-6)
    heading = geometry.angle_difference(hist[..., 2], ego[:, None, None, 2]) / np.pi
    np.testing.assert_allclose(tokens[..., 2][m], heading[m], atol=1e-6)
    np.testing.assert_allclose(tokens[..., 3][m], np.minimum(hist[..., 3] / 6.0, 2.0)[m], atol=1e-6)
    phi = np.broadcast_to(np.where(safe < N, svo[safe], 0.0)[..., None], m.shape)
    np.testing.assert_allclose(tokens[..., 4][m], phi[m], atol=1e-6)
    assert not tokens[~m].any()


@pytest.mark.sumo
def test_wrong_way_matches_the_heading_test_outside_junctions():
    sc = load_scenario("merge")
    poses = poses_near_the_road(sc, 400, 8)
    xy, heading = poses[:, :2], poses[:, 2]
    dist, _, _ = geometry.point_segment_distance(xy[:, None, :], sc.lane_seg_a[None], sc.lane_seg_b[None])
    diff = np.abs(geometry.wrap_angle(heading - sc.lane_seg_heading[np.argmin(dist, axis=1)]))
    ref = (diff > EV.wrong_lane_angle) & ~sc.junction.lookup(xy)
    j = sc.junction
    got = kernels.wrong_way(xy, heading, sc.lane_seg_a, sc.lane_seg_b, sc.lane_seg_heading, EV.wrong_lane_angle,
                            j.mask, j.x0, j.y0, j.res)
    assert ref.any() and (~ref).any()
    np.testing.assert_array_equal(got, ref)


def test_neighbours_within_matches_the_distance_matrix():
    rng = np.random.default_rng(9)
    xy = rng.uniform(0, 60, (25, 2))
    active = rng.random(25) < 0.7
    d = np.linalg.norm(xy[:, None] - xy[None], axis=-1)
    ref = (d <= 15.0) & active[:, None] & active[None, :] & ~np.eye(25, dtype=bool)
    np.testing.assert_array_equal(kernels.neighbours_within(xy, active, 15.0), ref)


@pytest.mark.sumo
def test_box_inside_agrees_at_right_angle_headings_on_a_grid():
    """Poses on a 0.05 m grid with headings at multiples of pi/2, where cos/sin round to 1e-16 and a box
    point can sit on a cell border: the midpoints must be computed as geometry does."""
    sc = load_scenario("bottleneck")
    r = sc.drivable
    xs = np.arange(r.x0 + 2, r.x0 + 2 + 60, 0.05)
    ys = np.arange(-12.0, 12.0, 0.05)
    gx, gy = np.meshgrid(xs[::7], ys[::3])
    n = gx.size
    heading = np.resize(np.array([0.0, np.pi / 2, -np.pi / 2, np.pi, -np.pi]), n)
    xy = np.c_[gx.ravel(), gy.ravel()]
    L, W = VEH.length * EV.offroad_box_scale, VEH.width * EV.offroad_box_scale
    ref = r.lookup(geometry.box_edge_points(xy, heading, L, W)).all(axis=1)
    got = kernels.box_inside(r.mask, r.x0, r.y0, r.res, xy, heading, L / 2, W / 2)
    np.testing.assert_array_equal(got, ref)


def reference_nearest_elements(xy, far, candidates, k, max_range):
    """The numpy definition (features.py before the kernel): squared float32 distance to the nearest point,
    out of range -> inf, ties to the lower element index, k smallest in order."""
    pts = far[candidates]
    d2 = ((pts[..., 0] - xy[:, None, None, 0].astype(np.float32)) ** 2
          + (pts[..., 1] - xy[:, None, None, 1].astype(np.float32)) ** 2).min(axis=2).astype(np.float64)
    d2[d2 > max_range**2] = np.inf
    d2 += candidates * 1e-9
    order = np.argsort(d2, axis=1, kind="stable")[:, :k]
    found = np.take_along_axis(d2, order, axis=1) < np.inf
    out = np.full((len(xy), k), -1, dtype=np.int64)
    kk = min(k, d2.shape[1])
    out[:, :kk] = np.where(found, np.take_along_axis(candidates, order, axis=1), -1)[:, :kk]
    return out


@pytest.mark.parametrize("k", [0, 1, 5, 40])
def test_nearest_elements_matches_the_numpy_definition(k):
    rng = np.random.default_rng(10)
    E, P = 30, 10
    far = rng.uniform(0, 200, (E + 1, P, 2)).astype(np.float32)
    far[E] = 1e9
    far[3, 5:] = 1e9  # padded points
    candidates = np.sort(rng.integers(0, E + 1, (12, 20)), axis=1)  # repeats and the dummy E included
    xy = rng.uniform(0, 200, (12, 2))
    got = kernels.nearest_elements(xy, far, candidates, k, 50.0)
    np.testing.assert_array_equal(got, reference_nearest_elements(xy, far, candidates, k, 50.0))


def reference_pid_bicycle(state, target_speed, target_steer, dt, substeps, c):
    """The numpy definition of dynamics.AgentDynamics.step before the kernel (all rows active)."""
    x, y, th, v, steer, s_int, s_prev, w_int, w_prev = (a.copy() for a in state)
    lr = c.wheelbase / 2
    for _ in range(substeps):
        e = target_speed - v
        grown = np.minimum(np.maximum(s_int + e * dt, -c.speed_integral_limit), c.speed_integral_limit)
        u = c.speed_kp * e + c.speed_ki * grown
        s_int = np.where(np.abs(u) < c.max_accel, grown, s_int)
        u = c.speed_kp * e + c.speed_ki * s_int
        if c.speed_kd:
            u += c.speed_kd * np.where(np.isnan(s_prev), 0.0, (e - s_prev) / dt)
            s_prev = e
        accel = np.minimum(np.maximum(u, -c.max_accel), c.max_accel)
        es = target_steer - steer
        w = c.steer_kp * es
        if c.steer_ki:
            w_int = w_int + es * dt
            w += c.steer_ki * w_int
        if c.steer_kd:
            w += c.steer_kd * np.where(np.isnan(w_prev), 0.0, (es - w_prev) / dt)
            w_prev = es
        rate = np.minimum(np.maximum(w, -c.max_steer_rate), c.max_steer_rate)
        steer = np.minimum(np.maximum(steer + rate * dt, -c.max_steer), c.max_steer)
        v = np.maximum(v + accel * dt, 0.0)
        beta = np.arctan(0.5 * np.tan(steer))
        step = v * dt
        x, y, th = x + step * np.cos(th + beta), y + step * np.sin(th + beta), th + step / lr * np.sin(beta)
    return x, y, (th + np.pi) % (2 * np.pi) - np.pi, v, steer


@pytest.mark.parametrize("gains", [{}, {"speed_kd": 0.3, "steer_ki": 0.5, "steer_kd": 0.2}])
def test_pid_bicycle_matches_the_numpy_definition(gains):
    c = VehicleConfig(**gains)
    rng = np.random.default_rng(11)
    n = 15
    state = [rng.uniform(-50, 50, n), rng.uniform(-50, 50, n), rng.uniform(-3, 3, n), rng.uniform(0, 6, n),
             rng.uniform(-0.5, 0.5, n), np.zeros(n), np.full(n, np.nan), np.zeros(n), np.full(n, np.nan)]
    ts, st = rng.uniform(0, 6, n), rng.uniform(-0.7, 0.7, n)
    ref = reference_pid_bicycle(state, ts, st, 0.025, 10, c)
    got = [a.copy() for a in state]
    kernels.pid_bicycle(*got, ts, st, 0.025, 10, c.wheelbase / 2, 0.5, c.speed_kp, c.speed_ki, c.speed_kd,
                        c.speed_integral_limit, c.max_accel, c.steer_kp, c.steer_ki, c.steer_kd, c.max_steer_rate, c.max_steer)
    for a, b in zip(got[:5], ref):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)


def test_direct_bicycle_matches_the_authors_model_written_out():
    """Universe's BicycleModel.forward as the authors coded it: x += v cos(th) dt, y += v sin(th) dt,
    th += v tan(delta) / L dt, then v += a dt, clipped to [0, v_max]."""
    c = VehicleConfig(control="direct")
    rng = np.random.default_rng(12)
    n = 15
    x, y, th, v = rng.uniform(-50, 50, n), rng.uniform(-50, 50, n), rng.uniform(-3, 3, n), rng.uniform(0, 6, n)
    accel, delta = rng.uniform(-5, 5, n), rng.uniform(-0.7, 0.7, n)
    rx, ry, rth, rv = x.copy(), y.copy(), th.copy(), v.copy()
    for _ in range(10):
        rx, ry, rth = rx + rv * np.cos(rth) * 0.025, ry + rv * np.sin(rth) * 0.025, rth + rv * np.tan(delta) / c.wheelbase * 0.025
        rv = np.clip(rv + accel * 0.025, 0.0, c.max_speed)
    steer = np.zeros(n)
    kernels.direct_bicycle(x, y, th, v, steer, accel, delta, 0.025, 10, c.wheelbase, c.max_speed)
    for a, b in zip((x, y, th, v, steer), (rx, ry, (rth + np.pi) % (2 * np.pi) - np.pi, rv, delta)):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)


def test_collisions_accept_an_empty_background_of_any_shape():
    from sumo_svo.events import collisions

    poses = np.array([[0.0, 0.0, 0.0, 1.0], [3.0, 0.0, 0.0, 1.0], [30.0, 0.0, 0.0, 1.0]])
    for bg in (np.zeros(0), np.zeros((0, 4))):
        assert collisions(poses, np.ones(3, dtype=bool), bg, VEH).tolist() == [True, True, False]
