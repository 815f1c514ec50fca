"""Stage 2: the recognition network, its dataset, its training and the recog source."""
import subprocess
import sys

import numpy as np
import pytest
import torch

from sumo_svo.config import ConfigError, EnvConfig, RecognitionModelConfig, RecognitionTrainConfig
from sumo_svo.features import AGENT, BACKGROUND, EGO
from sumo_svo.nn.recognition import RecognitionNetwork, target_mask
from sumo_svo.recognition.dataset import (FIELDS, DatasetError, fingerprint, load_dataset, read_manifest, read_shard,
                                          write_manifest, write_shard)
from tests.conftest import ROOT

CKPT = ROOT / "checkpoints" / "bottleneck-truesvo-sparse-s0" / "best.pt"
V, H, S = 17, 10, 46


def table(e: int = 30) -> dict:
    g = torch.Generator().manual_seed(0)
    return {"points": torch.randn(e, 10, 4, generator=g), "valid": torch.ones(e, 10, dtype=torch.bool),
            "kind": torch.randint(0, 3, (e,), generator=g)}


def random_obs(b: int = 3, seed: int = 0) -> dict:
    g = torch.Generator().manual_seed(seed)
    mask = torch.rand(b, V, H, generator=g) > 0.3
    mask[:, 0] = True
    vtype = torch.full((b, V), AGENT, dtype=torch.long)
    vtype[:, 0] = EGO
    vtype[:, 5] = BACKGROUND
    return {"vehicles": torch.randn(b, V, H, 6, generator=g), "vehicles_mask": mask, "vehicle_type": vtype,
            "static_id": torch.randint(-1, 30, (b, S), generator=g), "static_pose": torch.randn(b, S, 4, generator=g),
            "own_svo": torch.rand(b, generator=g)}


@pytest.mark.parametrize("variant", ["full", "wo-map", "wo-attention"])
def test_recognition_network_is_masked_and_permutation_invariant(variant):
    torch.manual_seed(0)
    net = RecognitionNetwork(RecognitionModelConfig.preset("small", variant), table(), 50.0, H).eval()
    obs = random_obs()
    with torch.no_grad():
        out = net(obs)
        assert out.shape == (3, V) and ((out > 0) & (out < 1)).all()  # squashed onto [0, 1]
        # Permuting the neighbour slots (1..V-1) permutes the outputs the same way.
        perm = torch.cat([torch.zeros(1, dtype=torch.long), 1 + torch.randperm(V - 1, generator=torch.Generator().manual_seed(1))])
        permuted = {k: (v[:, perm] if k in ("vehicles", "vehicles_mask", "vehicle_type") else v) for k, v in obs.items()}
        assert torch.allclose(net(permuted), out[:, perm], atol=1e-5)
        # Padding never matters: garbage in masked points changes nothing.
        noisy = dict(obs, vehicles=torch.where(obs["vehicles_mask"].unsqueeze(-1), obs["vehicles"], torch.randn_like(obs["vehicles"]) * 9))
        assert torch.allclose(net(noisy), out, atol=1e-5)
    if variant == "wo-attention":  # each output depends on its own slot only
        other = dict(obs, vehicles=obs["vehicles"].clone())
        other["vehicles"][:, 2] += 1.0
        with torch.no_grad():
            changed = net(other)
        assert torch.allclose(changed[:, 3:], out[:, 3:]) and not torch.allclose(changed[:, 2], out[:, 2])
    if variant == "wo-map":  # only route polylines are seen: moving a non-route polyline changes nothing
        kind = table()["kind"]
        other = dict(obs, static_pose=obs["static_pose"].clone())
        non_route = (obs["static_id"] >= 0) & (kind[obs["static_id"].clamp(min=0)] != 2)
        other["static_pose"][non_route] += 1.0
        with torch.no_grad():
            assert torch.allclose(net(other), out, atol=1e-5)


def synthetic_dataset(folder, episodes: int = 240, per_episode: int = 4, seed: int = 0) -> None:
    """Targets whose SVO is their mean speed: a recognisable function of the trajectory."""
    rng = np.random.default_rng(seed)
    n = episodes * per_episode
    vt = np.full((n, V), BACKGROUND, dtype=np.int8)
    vt[:, 0] = EGO
    vt[:, 1:5] = AGENT
    mask = np.zeros((n, V, H), dtype=bool)
    mask[:, :6] = True
    veh = rng.normal(0, 0.5, (n, V, H, 6)).astype(np.float32)
    svo = rng.uniform(0, 1, (n, V)).astype(np.float32)
    veh[..., 3] = svo[..., None] + rng.normal(0, 0.05, (n, V, H))
    arrays = {"vehicles": veh, "vehicles_mask": mask, "vehicle_type": vt, "static_id": np.full((n, S), -1),
              "static_pose": np.zeros((n, S, 4)), "own_svo": svo[:, 0], "target_svo": np.where(vt == AGENT, svo, 0),
              "target_mask": vt == AGENT, "episode": np.repeat(np.arange(episodes), per_episode),
              "seed": np.repeat(np.arange(episodes), per_episode), "step": np.tile(np.arange(per_episode), episodes)}
    folder.mkdir(parents=True, exist_ok=True)
    half = n // 2
    shards = []
    for i, sl in enumerate((slice(0, half), slice(half, n))):
        part = {k: v[sl] for k, v in arrays.items()}
        shards.append({"file": f"shard-{i:05d}.npz", "samples": len(part["own_svo"]),
                       "sha256": write_shard(folder / f"shard-{i:05d}.npz", part)})
    write_manifest(folder, {"format_version": 1, "complete": True, "scenario": "bottleneck", "samples": n,
                            "shards": shards, "episodes": episodes, "seed": 0, "actions": "synthetic",
                            "decision": {"path": "synthetic", "sha256": "0" * 64, "method": "truesvo"},
                            "env": EnvConfig(scenario="bottleneck").to_dict()})


@pytest.mark.sumo  # loads the bottleneck's network for the static table
def test_training_on_a_learnable_synthetic_dataset_beats_the_constant_predictor(tmp_path):
    from sumo_svo.checkpoint import IncompatibleCheckpointError
    from sumo_svo.recognition.train import RecognitionTrainer, load_recognition

    synthetic_dataset(tmp_path / "data")
    model = RecognitionModelConfig(variant="full", d_token=32, point_hidden=32, heads=4, decoder_hidden=64)
    cfg = RecognitionTrainConfig(model=model, lr=2e-3, batch_size=64, updates=500, eval_every=250, patience=5)
    summary = RecognitionTrainer(cfg, tmp_path / "data", tmp_path / "run", progress=False).run()
    assert summary["best_constant_mae"] > 0.2  # U[0, 1] targets
    assert summary["best_val_mae"] < 0.5 * summary["best_constant_mae"], summary
    rows = (tmp_path / "run" / "train.csv").read_text().splitlines()
    assert len([r for r in rows if not r.startswith("#")]) == 3  # header + 2 validations
    # Resume: a finished budget trains no further; a larger one continues from latest.pt.
    cfg.updates = 750
    again = RecognitionTrainer(cfg, tmp_path / "data", tmp_path / "run", resume=True, progress=False).run()
    assert again["updates"] == 750
    # Resuming on other samples (the data collected again) is refused, naming both fingerprints.
    synthetic_dataset(tmp_path / "other", seed=1)
    cfg.updates = 1000
    with pytest.raises(IncompatibleCheckpointError, match="trained on other samples than .*other holds"):
        RecognitionTrainer(cfg, tmp_path / "other", tmp_path / "run", resume=True, progress=False)
    from sumo_svo.features import FeatureBuilder
    from sumo_svo.scenario import load_scenario

    sc_cfg = EnvConfig(scenario="bottleneck")
    static = FeatureBuilder(load_scenario("bottleneck"), sc_cfg.observation, sc_cfg.vehicle).static_table()
    net, manifest = load_recognition(tmp_path / "run" / "best.pt", static_table=static)
    assert manifest["model"]["variant"] == "full" and manifest["baselines"]["chance_0.5"] == pytest.approx(0.25, abs=0.03)
    assert manifest["vehicle"]["control"] == "pid"  # how the collected agents moved, checked where it is used
    data_manifest = read_manifest(tmp_path / "data")
    assert manifest["dataset"]["fingerprint"] == fingerprint(data_manifest)  # which samples it learned
    changed = {**data_manifest, "shards": [{**data_manifest["shards"][0], "sha256": "f" * 64}, *data_manifest["shards"][1:]]}
    assert fingerprint(changed) != manifest["dataset"]["fingerprint"]
    with pytest.raises(IncompatibleCheckpointError, match="is a 'full' recognition network, not 'wo-map'"):
        load_recognition(tmp_path / "run" / "best.pt", static_table=static, variant="wo-map")


@pytest.mark.sumo  # loads the bottleneck's network for the static table
def test_sigterm_stops_recognition_training_with_a_checkpoint_and_the_resumed_run_is_the_uninterrupted_one(tmp_path):
    """SIGTERM (a sweep stopped, `kill`) mid-way between validations: the update in hand finishes, latest.pt
    holds it (not the last validation's), the run stops resumably, and resuming gives the weights of a run
    that was never stopped."""
    import os
    import signal

    from sumo_svo.checkpoint import load
    from sumo_svo.recognition.train import RecognitionTrainer

    synthetic_dataset(tmp_path / "data", episodes=40)
    model = RecognitionModelConfig(variant="full", d_token=16, point_hidden=16, heads=2, decoder_hidden=32)
    cfg = RecognitionTrainConfig(model=model, batch_size=32, updates=160, eval_every=100, patience=5)
    RecognitionTrainer(cfg, tmp_path / "data", tmp_path / "whole", progress=False).run()

    before = signal.getsignal(signal.SIGTERM)
    trainer = RecognitionTrainer(cfg, tmp_path / "data", tmp_path / "stopped", progress=False)
    step = trainer.opt.step

    def step_then_kill(*args, **kwargs):
        out = step(*args, **kwargs)
        if trainer.updates == 122:  # becomes update 123 once this step is counted
            os.kill(os.getpid(), signal.SIGTERM)
        return out

    trainer.opt.step = step_then_kill
    with pytest.raises(KeyboardInterrupt):
        trainer.run()
    assert signal.getsignal(signal.SIGTERM) is before
    state, manifest = load(tmp_path / "stopped" / "latest.pt")
    assert manifest["updates"] == 123 and not (tmp_path / "stopped" / ".lock").exists()
    resumed = RecognitionTrainer(cfg, tmp_path / "data", tmp_path / "stopped", resume=True, progress=False).run()
    assert resumed["updates"] == 160
    whole, _ = load(tmp_path / "whole" / "latest.pt")
    again, _ = load(tmp_path / "stopped" / "latest.pt")
    for name, weights in whole["model"].items():
        assert torch.equal(weights, again["model"][name]), name

    def log(run: str) -> list[list[str]]:  # train.csv without the columns that time the run
        rows = [r.split(",") for r in (tmp_path / run / "train.csv").read_text().splitlines() if not r.startswith("#")]
        keep = [k for k, name in enumerate(rows[0]) if name not in ("wall_s", "samples_per_s")]
        return [[r[k] for k in keep] for r in rows]

    assert log("stopped") == log("whole")  # the training error of the interrupted stretch included


def test_dataset_round_trip_and_bad_datasets(tmp_path):
    synthetic_dataset(tmp_path / "d", episodes=10, per_episode=2)
    data, manifest = load_dataset(tmp_path / "d")
    assert set(data) == set(FIELDS) and len(data["own_svo"]) == 20 and data["vehicles"].dtype == np.float16
    again = read_shard(tmp_path / "d" / "shard-00000.npz")
    assert all(np.array_equal(again[k], data[k][:10]) for k in FIELDS)
    with pytest.raises(DatasetError, match="collected on scenario 'bottleneck', not 'merge'"):
        load_dataset(tmp_path / "d", scenario="merge")
    with pytest.raises(DatasetError, match="collected with decision checkpoint synthetic"):
        load_dataset(tmp_path / "d", decision_sha256="f" * 64)
    shard = tmp_path / "d" / "shard-00001.npz"
    shard.write_bytes(shard.read_bytes()[:500])  # truncated
    with pytest.raises(DatasetError, match="shard-00001.npz differs from its manifest"):
        load_dataset(tmp_path / "d")
    with pytest.raises(DatasetError, match="unreadable"):
        read_shard(shard)
    with pytest.raises(DatasetError, match="no manifest.json"):
        load_dataset(tmp_path / "nothing")


@pytest.mark.sumo
def test_collection_is_identical_for_one_and_two_workers(tmp_path):
    code = ("import sys, json; from sumo_svo.recognition.collect import collect; "
            "m = collect(sys.argv[1], 'bottleneck', 700, sys.argv[2], seed=4, workers=int(sys.argv[3]), "
            "episodes_per_shard=1, env_overrides=['horizon=12'], progress=False); print(json.dumps(m['samples']))")
    for w in (1, 2):
        proc = subprocess.run([sys.executable, "-c", code, str(CKPT), str(tmp_path / f"w{w}"), str(w)],
                              capture_output=True, text=True)
        assert proc.returncode == 0, proc.stderr
        assert "bytes per sample" in proc.stderr
    a, ma = load_dataset(tmp_path / "w1")
    b, mb = load_dataset(tmp_path / "w2")
    assert ma["samples"] == mb["samples"] == 700 and [s["sha256"] for s in ma["shards"]] == [s["sha256"] for s in mb["shards"]]
    assert fingerprint(ma) == fingerprint(mb) and ma["versions"]["numba"] not in ("", None)  # what collected it
    assert all(np.array_equal(a[k], b[k]) for k in FIELDS)
    assert a["target_mask"].any() and set(np.unique(a["episode"])) == set(range(len(ma["shards"])))
    m = a["target_mask"]
    assert ((a["target_svo"][m] >= 0) & (a["target_svo"][m] <= 1)).all() and not a["target_svo"][~m].any()
    from sumo_svo.recognition.collect import collect

    # The same collection again finds it complete: nothing is run again or rewritten (the cut last shard too).
    stamps = {f: f.stat().st_mtime_ns for f in (tmp_path / "w1").iterdir()}
    again = collect(CKPT, "bottleneck", 700, tmp_path / "w1", seed=4, episodes_per_shard=1, env_overrides=["horizon=12"],
                    progress=False)
    assert again == ma and {f: f.stat().st_mtime_ns for f in (tmp_path / "w1").iterdir()} == stamps
    assert any(s.get("cut") for s in ma["shards"])
    with pytest.raises(DatasetError, match="other settings"):  # resuming into a folder of another collection
        collect(CKPT, "bottleneck", 700, tmp_path / "w1", seed=5, episodes_per_shard=1, env_overrides=["horizon=12"],
                progress=False)


@pytest.mark.sumo
def test_a_recognition_source_that_returns_the_truth_reproduces_true(tmp_path, make_env):
    from sumo_svo.evaluate import run_episode
    from sumo_svo.learned import LearnedPolicy, load_policy
    from sumo_svo.recognition.source import RecognitionSource
    import sumo_svo.recognition.source  # noqa: F401 (registers recog:PATH)
    from sumo_svo.svo_sources import parse_source

    class Oracle(RecognitionSource):
        def __init__(self):
            self.accumulate, self.spec = False, "oracle"
            self.reset(None)

        def estimate(self, env, rows):
            who = env.neighbour_index[rows]
            return np.where(who >= 0, env.svo[np.maximum(who, 0)], 0.0).astype(np.float32)

    env = make_env(scenario="bottleneck", n_agents=10, horizon=25)
    net, cfg = load_policy(CKPT, env=env)
    results = []
    for source in (parse_source("true"), Oracle()):
        pol = LearnedPolicy(net, cfg.method, source=source)
        actions = []
        res = run_episode(env, lambda e: actions.append(pol(e)) or actions[-1], 21)
        results.append((np.array(actions), res.summary))
        if isinstance(source, Oracle):
            assert source.episode_metrics()["recog_error"] == pytest.approx(0.0, abs=1e-6)
    assert np.array_equal(results[0][0], results[1][0]) and results[0][1] == results[1][1]


def test_recog_specs_give_clear_errors(tmp_path):
    import sumo_svo.recognition.source  # noqa: F401 (registers recog:PATH)
    from sumo_svo.svo_sources import parse_source

    with pytest.raises(ConfigError, match="no such recognition checkpoint.*accepted forms: .*recog:PATH"):
        parse_source(f"recog:{tmp_path / 'missing.pt'}")
    with pytest.raises(ConfigError, match="unknown neighbour SVO source 'recog'"):
        parse_source("recog")
    assert target_mask(torch.tensor([[0, 1, 2]]), torch.ones(1, 3, 2, dtype=torch.bool)).tolist() == [[False, True, False]]


@pytest.mark.sumo
def test_a_recognition_network_refuses_agents_that_move_under_another_control(make_env):
    from sumo_svo.config import VehicleConfig
    from sumo_svo.recognition import source as _recog  # noqa: F401 (registers recog:PATH)
    from sumo_svo.svo_sources import parse_source

    path = ROOT / "checkpoints" / "recog-bottleneck-sparse-full" / "best.pt"  # trained on PID-driven agents (no "vehicle": pid)
    env = make_env(scenario="bottleneck", n_agents=4, vehicle=VehicleConfig(control="direct"))
    env.reset(seed=0)
    with pytest.raises(ConfigError, match="control 'pid'.*'direct'"):
        parse_source(f"recog:{path}").estimate(env, np.arange(4))


@pytest.mark.sumo
def test_a_recognition_network_refuses_the_episodes_of_its_own_dataset(make_env):
    """Recog is evaluated on held-out episodes only: the committed bottleneck network's dataset was collected
    from seeds 0..289, so an episode with one of those seeds is refused; seed 100000 is estimated."""
    from sumo_svo.recognition import source as _recog  # noqa: F401 (registers recog:PATH)
    from sumo_svo.svo_sources import parse_source

    path = ROOT / "checkpoints" / "recog-bottleneck-sparse-full" / "best.pt"
    env = make_env(scenario="bottleneck", n_agents=4)
    src = parse_source(f"recog:{path}")
    for seed in (0, 289):
        env.reset(seed=seed)
        src.reset(seed)
        with pytest.raises(ConfigError, match=rf"episode seed {seed} is among the 290 episodes \(seeds 0..289\).*--seed"):
            src.estimate(env, np.arange(4))
    for seed in (290, 100000):
        env.reset(seed=seed)
        src.reset(seed)
        assert src.estimate(env, np.arange(4)).shape == (4, env.cfg.observation.max_vehicles)


def test_an_evaluation_on_a_recognition_datasets_episodes_is_refused_before_it_writes_anything(tmp_path, capsys):
    """eval and voi check the whole range of evaluation seeds before any CSV is opened (an existing CSV
    stays as it was); another map's dataset shares no episode."""
    from sumo_svo.cli import main
    from sumo_svo.recognition.source import RecognitionSource

    recog = ROOT / "checkpoints" / "recog-bottleneck-sparse-full" / "best.pt"
    decision = ROOT / "checkpoints" / "bottleneck-truesvo-sparse-s0" / "best.pt"
    old = tmp_path / "old.csv"
    old.write_text("an earlier evaluation\n")
    assert main(["eval", "--checkpoint", str(decision), "--episodes", "200", "--seed", "200", "--neighbour-svo",
                 f"recog:{recog}", "--csv", str(old), "--quiet"]) == 2
    assert "episode seeds 200..289 (of 200..399) are among the 290 episodes (seeds 0..289)" in capsys.readouterr().err
    assert old.read_text() == "an earlier evaluation\n"
    assert main(["voi", "--checkpoint", str(decision), "--episodes", "5", "--sources", "true", f"recog:{recog}",
                 "--out", str(tmp_path / "voi"), "--quiet"]) == 2  # the seed default 0
    assert "episode seeds 0..4" in capsys.readouterr().err and not (tmp_path / "voi" / "eval-true.csv").exists()
    RecognitionSource(str(recog)).check_held_out(0, 200, "merge")  # another map: nothing shared


def test_a_voi_report_recomputed_from_csvs_refuses_a_recognition_sources_own_episodes(tmp_path, capsys):
    """`voi --from-csv` holds to the held-out rule too: the committed TrueSVO evaluation's CSVs, relabelled as
    a recog source's, give no report when their seeds are moved onto the committed bottleneck network's
    dataset (seeds 0..289); at their own held-out seeds (100000..100199) they give one."""
    import pandas as pd

    from sumo_svo.cli import main
    from sumo_svo.voi import slug

    recog = ROOT / "checkpoints" / "recog-bottleneck-sparse-full" / "best.pt"
    decision = ROOT / "checkpoints" / "bottleneck-truesvo-s0" / "best.pt"
    committed = ROOT / "docs" / "results" / "stage1" / "bottleneck-truesvo-s0" / "voi"
    sources = ["true", f"recog:{recog}"]

    def write(name: str, seed_shift: int):
        out = tmp_path / name
        out.mkdir()
        episodes = pd.read_csv(committed / "eval-true.csv", comment="#")
        episodes["seed"] += seed_shift
        for spec in sources:
            episodes.to_csv(out / f"eval-{slug(spec)}.csv", index=False)
            (out / f"agents-{slug(spec)}.csv").write_bytes((committed / "agents-true.csv").read_bytes())
        return out

    args = ["voi", "--checkpoint", str(decision), "--episodes", "200", "--sources", *sources, "--from-csv",
            "--resamples", "100", "--quiet"]
    seen = write("seen", -100000 + 90)  # seeds 90..289
    assert main([*args, "--out", str(seen)]) == 2
    assert "episode seeds 90..289 (of 90..289) are among the 290 episodes (seeds 0..289)" in capsys.readouterr().err
    assert not (seen / "voi.md").exists()
    held_out = write("held-out", 0)
    assert main([*args, "--out", str(held_out)]) == 0
    assert "| `true` | 87.7 [" in (held_out / "voi.md").read_text()  # the committed report's row
