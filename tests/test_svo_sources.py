"""SVO sources fill only the neighbour slots; the method decides the ego's; errors name the accepted forms."""
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from sumo_svo.config import ConfigError, TrainConfig
from sumo_svo.features import AGENT, BACKGROUND, EGO, SVO_COLUMN
from sumo_svo.methods import METHODS, get_method, svo_inputs
from sumo_svo.stats import bootstrap_mean, paired_difference, ratio_bootstrap, seeds_bootstrap
from sumo_svo.svo_sources import NoiseSource, parse_source
from sumo_svo.voi import slug, svo_spread, yield_counts

ROOT = Path(__file__).resolve().parents[1]


def observation(n: int = 3) -> dict:
    """n observers, 5 slots: ego, two learned agents, a background vehicle, an empty slot."""
    rng = np.random.default_rng(0)
    vehicles = np.zeros((n, 5, 10, 7), dtype=np.float32)
    mask = np.zeros((n, 5, 10), dtype=bool)
    mask[:, :4] = True
    vtype = np.tile(np.array([EGO, AGENT, AGENT, BACKGROUND, AGENT], dtype=np.int8), (n, 1))
    svo = rng.uniform(0.05, 0.95, (n, 3))
    for s in range(3):
        vehicles[:, s, :, SVO_COLUMN] = svo[:, s, None]
    return {"vehicles": vehicles, "vehicles_mask": mask, "vehicle_type": vtype}, svo


@pytest.mark.parametrize("spec", ["true", "constant:0.25", "noise", "none"])
def test_sources_fill_only_learned_neighbour_slots_and_keep_the_ego_true(spec):
    obs, svo = observation()
    src = parse_source(spec)
    src.reset(7)
    out = svo_inputs(obs, "truesvo", src)
    assert np.allclose(out[:, 0], np.stack([svo[:, 0], np.ones(3)], 1))  # ego: its own true SVO, known
    assert not out[:, 3:].any()  # background and empty slots: [0, 0] whatever the source
    if spec == "true":
        assert np.allclose(out[:, 1:3, 0], svo[:, 1:3]) and (out[:, 1:3, 1] == 1).all()
    elif spec == "constant:0.25":
        assert np.allclose(out[:, 1:3], [0.25, 1.0])
    elif spec == "noise":
        assert (out[:, 1:3, 1] == 1).all() and not np.allclose(out[:, 1:3, 0], svo[:, 1:3])
    else:
        assert not out[:, 1:3].any()


def test_none_gives_the_neighbours_macads_input():
    obs, _ = observation()
    assert np.array_equal(svo_inputs(obs, "truesvo", parse_source("none"))[:, 1:], svo_inputs(obs, "macad")[:, 1:])
    assert not svo_inputs(obs, "macad").any()  # MACAD sees no SVO anywhere, its own included


def test_noise_replays_per_seed_and_differs_between_seeds():
    obs, _ = observation()

    def episode(seed):
        src = NoiseSource()
        src.reset(seed)
        return np.stack([svo_inputs(obs, "truesvo", src) for _ in range(4)])

    a, b, c = episode(3), episode(3), episode(4)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)
    assert not np.array_equal(a[0], a[1])  # fresh draws every decision
    assert ((a[..., 1:3, 0] >= 0) & (a[..., 1:3, 0] <= 1)).all()


def test_noise_draws_from_the_listed_choices_of_the_environment():
    from types import SimpleNamespace

    from sumo_svo.config import EnvConfig

    obs, _ = observation(50)
    src = NoiseSource()
    src.reset(1)
    env = SimpleNamespace(cfg=EnvConfig(svo="choice:0,1").validate())
    values = svo_inputs(obs, "truesvo", src, env=env)[:, 1:3, 0]
    assert set(np.unique(values)) == {0.0, 1.0}  # inside the training distribution, both values drawn


def test_choice_svo_draws_only_the_listed_values_and_refuses_bad_lists():
    from sumo_svo.config import EnvConfig

    cfg = EnvConfig(svo="choice:0,0.5,1").validate()
    phi = cfg.draw_svo(np.random.default_rng(0), 300)
    assert set(np.unique(phi)) == {0.0, 0.5, 1.0} and cfg.fixed_svo() is None
    assert EnvConfig().validate().draw_svo(np.random.default_rng(2), 4).tolist() == \
        np.random.default_rng(2).uniform(0, 1, 4).tolist()  # "random" draws what it always drew
    for bad in ("choice:", "choice:0,x", "choice:0,2", "0.2,0.4"):
        with pytest.raises(ConfigError, match="svo="):
            EnvConfig(svo=bad).validate()


@pytest.mark.parametrize("spec,needle", [("oracle", "unknown neighbour SVO source 'oracle'"),
                                         ("constant:1.5", "X must be a number in [0, 1]"),
                                         ("constant:abc", "X must be a number in [0, 1]"),
                                         ("constant", "unknown neighbour SVO source"),
                                         ("true:1", "unknown neighbour SVO source")])
def test_bad_source_specs_name_the_accepted_forms(spec, needle):
    with pytest.raises(ConfigError) as err:
        parse_source(spec)
    assert needle in str(err.value)
    if "unknown" in needle:
        assert "constant:X" in str(err.value) and "noise" in str(err.value)


def test_registry_rejects_an_unknown_method_with_the_known_ones(tmp_path):
    with pytest.raises(ConfigError, match="unknown method 'copo2'.*truesvo, ownsvo, macad"):
        get_method("copo2")
    from sumo_svo.rl.trainer import Trainer

    with pytest.raises(ConfigError, match="unknown method"):  # before a run folder or SUMO is touched
        Trainer(TrainConfig(method="copo2"), tmp_path / "run")
    assert not (tmp_path / "run").exists()
    assert {"truesvo", "macad"} <= set(METHODS)


def test_ownsvo_sees_its_own_svo_and_none_of_its_neighbours():
    obs, svo = observation()
    out = svo_inputs(obs, "ownsvo")
    assert np.allclose(out[:, 0], np.stack([svo[:, 0], np.ones(3)], 1))
    assert np.array_equal(out[:, 1:], svo_inputs(obs, "macad")[:, 1:])  # the neighbours as MACAD sees them
    assert np.array_equal(out, svo_inputs(obs, "truesvo", parse_source("none")))


def test_method_rewards_come_from_the_named_terms():
    terms = {"mixed": np.array([1.0, 2.0]), "own": np.array([3.0, 4.0]), "neighbour_mean": np.array([5.0, 6.0])}
    assert np.array_equal(get_method("truesvo").reward(terms), terms["mixed"])
    assert np.array_equal(get_method("macad").reward(terms), terms["own"])
    assert np.array_equal(get_method("ownsvo").reward(terms), terms["mixed"])


def test_paired_bootstrap_covers_a_known_difference_and_excludes_zero():
    rng = np.random.default_rng(1)
    base = rng.normal(70, 10, 200)  # episode-to-episode spread much larger than the effect
    a = base + 3.0 + rng.normal(0, 1, 200)
    m, lo, hi = paired_difference(a, base, resamples=4000)
    assert lo < 3.0 < hi and lo > 0
    _, ulo, uhi = bootstrap_mean(a - base.mean(), resamples=4000)  # unpaired would be much wider
    assert (hi - lo) < 0.5 * (uhi - ulo)
    with pytest.raises(ValueError, match="same episodes"):
        paired_difference(a, base[:-1])


def test_seed_bootstrap_widens_with_seed_spread_and_ratio_is_exact():
    rng = np.random.default_rng(2)
    same = [rng.normal(50, 5, 100) for _ in range(3)]
    spread = [rng.normal(mu, 5, 100) for mu in (30, 50, 70)]
    _, lo1, hi1 = seeds_bootstrap(same, resamples=2000)
    _, lo2, hi2 = seeds_bootstrap(spread, resamples=2000)
    assert hi2 - lo2 > 3 * (hi1 - lo1)
    r, lo, hi = ratio_bootstrap(np.array([1, 2, 3]), np.array([2, 4, 6]), resamples=500)
    assert r == pytest.approx(0.5) and lo == pytest.approx(0.5) and hi == pytest.approx(0.5)


def test_two_methods_seeds_are_resampled_apart_and_only_the_same_runs_pair_by_seed():
    from sumo_svo.stats import paired_seeds_difference, seed_t_interval, seeds_difference, t_quantile

    rng = np.random.default_rng(3)
    episode = rng.normal(0, 10, 200)  # what each evaluation episode does to every run (paired)
    luck = (-8.0, 0.0, 8.0)  # each training seed's own luck; a separate training's seed s does not share it
    a = [60 + episode + u + rng.normal(0, 1, 200) for u in luck]
    b = [55 + episode + u + rng.normal(0, 1, 200) for u in luck]  # the same lucks at the same positions
    m, lo, hi = seeds_difference(a, b, resamples=4000)
    assert m == pytest.approx(np.mean(a) - np.mean(b)) and lo < 0 < 5 < hi  # the seeds' luck swamps the +5
    _, plo, phi = paired_seeds_difference(a, b, resamples=4000)
    assert 4.5 < plo < 5 < phi < 5.5  # pairing by position would cancel luck that the trainings do not share
    # no seed luck, a large episode effect shared by every run: the shared episode draw cancels it
    flat_a = [60 + episode + rng.normal(0, 1, 200) for _ in range(3)]
    flat_b = [55 + episode + rng.normal(0, 1, 200) for _ in range(3)]
    _, flo, fhi = seeds_difference(flat_a, flat_b, resamples=4000)
    assert 4.6 < flo < 5 < fhi < 5.4  # (drawing episodes apart per method would give about 5 +- 2)
    m2, _, _ = seeds_difference(a[:2], b, resamples=100)  # the sides may hold other seed counts
    assert m2 == pytest.approx(np.mean([x.mean() for x in a[:2]]) - np.mean([x.mean() for x in b]))
    with pytest.raises(ValueError, match="same episodes"):
        seeds_difference(a, [x[:-1] for x in b], resamples=10)
    # one trained run evaluated twice: its luck cancels seed by seed, and the pairing is right
    twice = [x - 1.0 + rng.normal(0, 0.1, 200) for x in a]
    _, tlo, thi = paired_seeds_difference(a, twice, resamples=4000)
    assert 0.9 < tlo < 1.0 < thi < 1.1

    # The interval from the seed means, exactly: Student's t quantiles, Welch's and the paired interval.
    for df, q in ((1, 12.7062), (2, 4.3027), (4, 2.7764), (30, 2.0423)):
        assert t_quantile(0.975, df) == pytest.approx(q, abs=1e-3)
    ma, mb = np.array([x.mean() for x in a]), np.array([x.mean() for x in b])
    d, wlo, whi = seed_t_interval(a, b, paired=False)
    se = (ma.var(ddof=1) / 3 + mb.var(ddof=1) / 3) ** 0.5  # equal spreads and counts: 4 degrees of freedom
    assert d == pytest.approx(ma.mean() - mb.mean()) and whi - d == pytest.approx(t_quantile(0.975, 4) * se, rel=1e-3)
    assert wlo < lo and whi > hi  # wider than the bootstrap over 3 seeds
    d, plo, phi = seed_t_interval(a, twice, paired=True)
    diffs = ma - np.array([x.mean() for x in twice])
    assert phi - d == pytest.approx(t_quantile(0.975, 2) * diffs.std(ddof=1) / 3 ** 0.5, rel=1e-3)
    assert seed_t_interval(a[:1], b, paired=False) is None and seed_t_interval(a[:1], twice[:1], paired=True) is None


def test_yield_counts_pairs_agents_of_other_routes_within_the_window():
    agents = pd.DataFrame({
        "episode": [0, 0, 0, 0, 1, 1],
        "svo": [0.1, 0.9, 0.5, 0.2, 0.3, 0.8],
        "route": ["a", "b", "a", "c", "a", "b"],
        "conflict": ["neck"] * 6,
        "conflict_step": [10, 12, 11, 40, 20, 18],
    })
    k, n = yield_counts(agents, window_steps=4)
    # episode 0: (0.1 a @10, 0.9 b @12) lower first; (0.5 a @11, 0.9 b @12) lower first; (0.1, 0.5) same route;
    # the agent at step 40 is out of the window. Episode 1: (0.3 @20, 0.8 @18) higher first.
    assert list(n) == [2, 1] and list(k) == [2, 0]


def test_svo_spread_bins_and_gap():
    agents = pd.DataFrame({"episode": [0, 0, 1, 1], "svo": [0.05, 0.95, 0.1, 0.9], "success": [1, 1, 1, 0],
                           "speed": [0.8, 0.6, 0.9, 0.5], "arrived": [1, 0, 1, 0]})
    out = svo_spread(agents, resamples=200, seed=0)
    assert out["bins"][0]["speed"] == pytest.approx(85.0) and out["bins"][-1]["speed"] == pytest.approx(55.0)
    assert out["speed_gap"][0] == pytest.approx(-30.0)


def test_source_slugs_are_file_names():
    assert slug("constant:0.5") == "constant-0.5" and slug("true") == "true"
    assert slug("recog:runs/x/best.pt") == "recog-x" and slug("recog-mean:a/net.pt") == "recog-mean-net"


def test_reuse_recognises_an_evaluation_already_written(tmp_path):
    # The metadata is JSON: the config's tuples (spawn_speed) come back as lists, and must still compare equal.
    import json

    from sumo_svo.checkpoint import sha256
    from sumo_svo.config import EnvConfig
    from sumo_svo.voi import already_evaluated

    cfg = EnvConfig(scenario="bottleneck", n_agents=20, spawn="sparse").validate()  # as voi validates it; a metadata
    # line written before layouts means the layout of that time, sparse (the bottleneck's default since is paper)
    ck = tmp_path / "best.pt"
    ck.write_bytes(b"weights")
    legacy = cfg.to_dict()
    del legacy["spawn"], legacy["spawn_length"], legacy["spawn_spacing"]  # written before spawn layouts
    for saved in (cfg.to_dict(), legacy):
        meta = {"checkpoint_sha256": sha256(ck), "neighbour_svo": "true", "config": saved}
        (tmp_path / "eval-true.csv").write_text("# " + json.dumps(meta) + "\nepisode,seed\n0,5\n1,6\n")
        (tmp_path / "agents-true.csv").write_text("# {}\nepisode,agent\n0,a\n1,a\n")
        assert already_evaluated(tmp_path, "true", str(ck), 2, 5, cfg, sha256(ck))
    assert not already_evaluated(tmp_path, "true", str(ck), 2, 6, cfg, sha256(ck))  # other seeds
    assert not already_evaluated(tmp_path, "true", str(ck), 2, 5, EnvConfig(scenario="merge", n_agents=20).validate(), sha256(ck))
    assert not already_evaluated(tmp_path, "true", str(ck), 2, 5, EnvConfig(scenario="bottleneck", n_agents=20, spawn="paper").validate(), sha256(ck))
    ck.write_bytes(b"other weights")
    assert not already_evaluated(tmp_path, "true", str(ck), 2, 5, cfg, sha256(ck))  # best.pt changed


def test_a_recognition_evaluation_is_reused_only_for_the_same_network_file(tmp_path):
    # The path names the network; its SHA-256, recorded in the CSVs, says which: a network retrained at the
    # same path (a run's best.pt, a re-kept checkpoint) is not the one evaluated, and is evaluated again.
    import json
    import shutil

    from sumo_svo.checkpoint import sha256
    from sumo_svo.config import EnvConfig
    from sumo_svo.recognition.source import RecognitionSource
    from sumo_svo.voi import already_evaluated

    net = tmp_path / "net" / "best.pt"
    net.parent.mkdir()
    for name in ("best.pt", "best.json"):
        shutil.copy(ROOT / "checkpoints" / "recog-bottleneck-sparse-full" / name, net.parent / name)
    src = RecognitionSource(str(net))
    assert src.fingerprint == sha256(net)
    cfg = EnvConfig(scenario="bottleneck", n_agents=20).validate()
    ck = tmp_path / "best.pt"
    ck.write_bytes(b"weights")
    spec = f"recog:{net}"
    out = tmp_path / "voi"
    out.mkdir()

    def written(**extra):
        meta = {"checkpoint_sha256": sha256(ck), "neighbour_svo": spec, "config": cfg.to_dict(), **extra}
        (out / "eval-recog-net.csv").write_text("# " + json.dumps(meta) + "\nepisode,seed\n0,5\n")
        (out / "agents-recog-net.csv").write_text("# {}\nepisode,agent\n0,a\n")
        return already_evaluated(out, spec, str(ck), 1, 5, cfg, sha256(ck), source_sha=src.fingerprint)

    assert written(neighbour_svo_sha256=src.fingerprint)
    assert not written(neighbour_svo_sha256="0" * 64)  # another network at that path
    assert not written()  # written before the SHA was recorded: cannot tell, so evaluated again
    # The same file evaluated at another path (runs/ before `sumo-svo keep` copied it to checkpoints/) holds;
    # the same file under the other kind (recog-mean accumulates over the episode) does not.
    assert written(neighbour_svo_sha256=src.fingerprint, neighbour_svo="recog:runs/elsewhere/best.pt")
    assert not written(neighbour_svo_sha256=src.fingerprint, neighbour_svo=f"recog-mean:{net}")
    with open(net, "ab") as fh:  # the file changes after the source was made (a training writing it)
        fh.write(b"\0")
    with pytest.raises(ConfigError, match="changed since this evaluation began"):
        src._ensure(type("Env", (), {"scenario": type("S", (), {"name": "bottleneck"})(), "features": None})())


def test_reuse_from_takes_a_kept_evaluation_only_after_the_same_check(tmp_path):
    import json

    from sumo_svo.checkpoint import sha256
    from sumo_svo.config import EnvConfig
    from sumo_svo.voi import reused

    cfg = EnvConfig(scenario="bottleneck", n_agents=20).validate()
    ck = tmp_path / "best.pt"
    ck.write_bytes(b"weights")
    kept, out = tmp_path / "kept", tmp_path / "out"
    kept.mkdir()
    out.mkdir()
    meta = {"checkpoint_sha256": sha256(ck), "neighbour_svo": "true", "config": cfg.to_dict()}
    (kept / "eval-true.csv").write_text("# " + json.dumps(meta) + "\nepisode,seed\n0,5\n1,6\n")
    (kept / "agents-true.csv").write_text("# {}\nepisode,agent\n0,a\n1,a\n")
    (out / "eval-true.csv").write_text("# {}\nepisode,seed\n0,9\n")  # another evaluation's, to be replaced

    assert not reused(out, kept, "true", str(ck), 2, 6, cfg, sha256(ck))  # other seeds: not taken
    assert not reused(out, kept, "true", str(ck), 2, 5, cfg, "0" * 64)  # another checkpoint: not taken
    assert not reused(out, None, "true", str(ck), 2, 5, cfg, sha256(ck))
    assert (out / "eval-true.csv").read_text().endswith("0,9\n") and not (out / "agents-true.csv").exists()
    assert reused(out, kept, "true", str(ck), 2, 5, cfg, sha256(ck))
    for name in ("eval-true.csv", "agents-true.csv"):
        assert (out / name).read_bytes() == (kept / name).read_bytes()
    (kept / "eval-true.csv").unlink()
    assert reused(out, kept, "true", str(ck), 2, 5, cfg, sha256(ck))  # now held in out itself

    # Fig. 3's evaluations need no agents CSV (its tables read the episode CSVs): kept without one, taken only
    # when the caller says so, and a stale agents CSV in out (another evaluation's) goes
    (kept / "eval-true.csv").write_bytes((out / "eval-true.csv").read_bytes())
    (kept / "agents-true.csv").unlink()
    fresh = tmp_path / "fresh"
    fresh.mkdir()
    (fresh / "agents-true.csv").write_text("# {}\nepisode,agent\n0,b\n")
    assert not reused(fresh, kept, "true", str(ck), 2, 5, cfg, sha256(ck))
    assert reused(fresh, kept, "true", str(ck), 2, 5, cfg, sha256(ck), agents=False)
    assert (fresh / "eval-true.csv").exists() and not (fresh / "agents-true.csv").exists()
