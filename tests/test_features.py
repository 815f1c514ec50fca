import numpy as np
import pytest

from sumo_svo.features import AGENT, BACKGROUND, EGO, SVO_COLUMN, recognition_view
from sumo_svo.scenario import ROUTE

pytestmark = pytest.mark.sumo


@pytest.fixture
def stepped(make_env):
    env = make_env(scenario="merge", n_agents=20)
    env.reset(seed=4)
    for _ in range(5):
        res = env.step(np.tile([0.3, 0.0], (env.n, 1)))
    return env, res


def test_every_observation_lies_in_the_space(stepped):
    env, res = stepped
    for i in np.flatnonzero(res.active):
        assert env.observation_space.contains({k: v[i] for k, v in res.obs.items()})


def test_ego_slot_is_the_origin_of_its_own_frame(stepped):
    env, res = stepped
    v = res.obs["vehicles"][res.active]
    assert np.allclose(v[:, 0, -1, :3], 0.0, atol=1e-6)  # x, y, heading of the ego now
    assert np.allclose(v[:, 0, -1, 3], env.dynamics.poses[res.active, 3] / 6.0, atol=1e-5)
    assert (res.obs["vehicle_type"][res.active, 0] == EGO).all()
    assert res.obs["vehicles_mask"][res.active, 0, -1].all()
    assert res.obs["vehicles_mask"][res.active, 0, :].sum(1).min() == 6  # reset + 5 steps of history


def test_neighbours_are_sorted_by_distance_and_identified(stepped):
    env, res = stepped
    R = env.cfg.observation.perception_range
    for i in np.flatnonzero(res.active):
        v, m = res.obs["vehicles"][i], res.obs["vehicles_mask"][i]
        present = m[1:, -1]
        d = np.linalg.norm(v[1:, -1, :2], axis=1)[present] * R
        assert np.all(np.diff(d) >= -1e-4)
        ids = res.info["neighbour_index"][i]
        assert ids[0] == i
        for slot, j in enumerate(ids[1:], start=1):
            if j < 0:
                continue
            assert res.obs["vehicle_type"][i, slot] == AGENT
            true_d = np.linalg.norm(env.dynamics.poses[j, :2] - env.dynamics.poses[i, :2])
            assert np.linalg.norm(v[slot, -1, :2]) * R == pytest.approx(true_d, abs=1e-3)
            assert v[slot, -1, SVO_COLUMN] == pytest.approx(env.svo[j], abs=1e-6)


def test_padding_is_zero_and_masked(stepped):
    _, res = stepped
    v, m = res.obs["vehicles"], res.obs["vehicles_mask"]
    assert np.all(v[~m] == 0.0)
    s, sm = res.obs["static"], res.obs["static_mask"]
    assert np.all(s[~sm] == 0.0)
    inactive = ~res.active
    assert not m[inactive].any() and not sm[inactive].any()


def test_route_slots_hold_only_the_agents_own_route(stepped):
    env, res = stepped
    k = env.cfg.observation.max_map_elements
    t = res.obs["static_type"][res.active]
    sm = res.obs["static_mask"][res.active]
    assert (t[:, k:][sm[:, k:].any(-1)] == ROUTE).all()
    assert (t[:, :k] != ROUTE).all()
    assert sm[:, k:].any(-1).sum(1).min() >= 1  # every agent sees a piece of its path


def test_recognition_view_drops_only_the_svo(stepped):
    _, res = stepped
    v = res.obs["vehicles"]
    r = recognition_view(v)
    assert r.shape[-1] == v.shape[-1] - 1
    assert np.array_equal(r[..., :SVO_COLUMN], v[..., :SVO_COLUMN])
    assert np.array_equal(r[..., SVO_COLUMN:], v[..., SVO_COLUMN + 1 :])


def test_background_vehicles_are_observed_with_their_type(make_env):
    env = make_env(scenario="bottleneck", n_agents=8, background_rate=3600.0)
    env.reset(seed=1)
    seen = False
    for _ in range(30):
        res = env.step(np.tile([-1.0, 0.0], (env.n, 1)))
        if (res.obs["vehicle_type"] == BACKGROUND).any():
            seen = True
            break
    assert seen and len(env.background_ids) > 0
    rows = res.obs["vehicle_type"] == BACKGROUND
    assert np.all(res.obs["vehicles"][rows][..., SVO_COLUMN] == 0.0)


@pytest.mark.parametrize("scenario", ["bottleneck", "merge"])
def test_candidate_grid_selects_exactly_what_a_full_search_selects(make_env, scenario):
    env = make_env(scenario=scenario, n_agents=4)
    fb = env.features
    rng = np.random.default_rng(0)
    xmin, ymin, xmax, ymax = env.scenario.bounds
    xy = np.c_[rng.uniform(xmin - 60, xmax + 60, 400), rng.uniform(ymin - 60, ymax + 60, 400)]
    everything = np.broadcast_to(np.arange(len(fb._map_far)), (len(xy), len(fb._map_far)))
    k = env.cfg.observation.max_map_elements
    full = fb._nearest_static(xy, fb._map_far, np.ascontiguousarray(everything), k)
    grid = fb._nearest_static(xy, fb._map_far, fb._grid.candidates(xy), k)
    assert np.array_equal(full, grid)
