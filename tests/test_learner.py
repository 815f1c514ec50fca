"""The learner seam: the trainer loop, the replay memory and checkpoints work with any learner that
follows rl/learner.py's protocol; evaluation loads only the actor; old checkpoints keep evaluating to
the rows they gave before."""
from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
import torch
from torch import nn

from sumo_svo import checkpoint as ckpt
from sumo_svo.config import EnvConfig, ModelConfig, SACConfig, TrainConfig
from sumo_svo.errors import ConfigError
from sumo_svo.methods import METHODS, Method, get_method, register
from sumo_svo.rl.learner import Learner, build_learner
from sumo_svo.rl.sac import SAC

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.sumo


class _Still(nn.Module):
    def act(self, obs, deterministic=False):
        return torch.zeros(obs["vehicles"].shape[0], 2)


class CountingLearner:
    """A learner that is not SAC: drives straight at half speed, counts its updates, and needs a
    per-agent coefficient stored with each transition (as CoPO's LCF)."""

    loss_names = ("seen_coef",)
    transition_fields = {"coef": np.float32}

    def __init__(self, cfg, static_table, device):
        self.updates = 0
        self.net = _Still()

    def act(self, obs, deterministic=False):
        return np.tile([0.0, 0.0], (obs["vehicles"].shape[0], 1))

    def update(self, batch):
        self.updates += 1
        return {"seen_coef": float(batch["extras"]["coef"].mean())}

    def acting_policy(self):
        return self.net

    def actor_state(self):
        return {}

    def episode_extras(self, env, rng):
        return {"coef": np.full(env.n, 0.25, dtype=np.float32)}

    def state_dict(self):
        return {"updates": self.updates}

    def load_state_dict(self, state):
        self.updates = int(state["updates"])


@pytest.fixture
def counting_method():
    method = register(Method("counting-test", "a test learner", ego_svo=False, training_source="none",
                             reward=lambda t: t["own"], learner=f"{__name__}:CountingLearner"))
    yield method
    METHODS.pop(method.name)


def tiny(method: str, steps: int) -> TrainConfig:
    return TrainConfig(env=EnvConfig(scenario="bottleneck", n_agents=4, horizon=20),
                       model=ModelConfig(d_vehicle=12, d_svo=4, point_hidden=8, heads=2, head_hidden=32),
                       sac=SACConfig(learning_starts=40, batch_size=16, buffer_size=3000),
                       total_steps=steps, eval_every=0, eval_episodes=1, eval_agents=4, checkpoint_every=30, seed=2,
                       method=method)


def test_sac_follows_the_protocol_and_is_the_default_learner():
    from sumo_svo.features import FeatureBuilder
    from sumo_svo.scenario import load_scenario

    cfg = tiny("truesvo", 1).validate()
    table = FeatureBuilder(load_scenario("bottleneck"), cfg.env.observation, cfg.env.vehicle).static_table()
    learner = build_learner(get_method("truesvo"), cfg, table, torch.device("cpu"))
    assert type(learner) is SAC and isinstance(learner, Learner)
    assert learner.loss_names == ("alpha", "critic_loss", "actor_loss")  # train.csv's columns as before the seam
    # The actor state is exactly what the acting network loads.
    from sumo_svo.nn.decision import ActingPolicy

    acting = ActingPolicy(cfg.model, {k: torch.as_tensor(v) for k, v in table.items()}, 50.0)
    acting.load_state_dict(learner.actor_state())


def test_a_method_naming_a_missing_learner_is_refused_by_name():
    broken = Method("broken", "", ego_svo=False, training_source="none", reward=lambda t: t["own"], learner="nowhere:Nope")
    with pytest.raises(ConfigError, match="learner 'nowhere:Nope'.*cannot be loaded"):
        build_learner(broken, tiny("macad", 1), {}, torch.device("cpu"))


def test_the_trainer_runs_a_learner_that_is_not_sac_and_stores_its_fields(tmp_path, counting_method):
    from sumo_svo.rl.trainer import Trainer

    t = Trainer(tiny("counting-test", 60), tmp_path / "r", progress=False)
    summary = t.run()
    assert summary["updates"] > 0 and summary["updates"] == t.learner.updates
    rows = list(csv.DictReader(line for line in open(tmp_path / "r" / "train.csv") if not line.startswith("#")))
    assert "seen_coef" in rows[0] and "critic_loss" not in rows[0]  # the columns are the learner's
    assert float(rows[-1]["seen_coef"]) == pytest.approx(0.25)  # the per-transition field came back in batches
    state, manifest = ckpt.load(tmp_path / "r" / "final.pt")
    assert state["learner"]["updates"] == t.learner.updates and manifest["learner"].endswith(":CountingLearner")
    resumed = Trainer(tiny("counting-test", 80), tmp_path / "r", resume=True, progress=False)
    assert resumed.learner.updates == t.learner.updates  # its state came back through the seam


@pytest.mark.parametrize("run, results", [("bottleneck-macad-sparse-s0", "bottleneck-macad-s0"), ("merge-truesvo-s0", "merge-truesvo-s0")])
def test_committed_checkpoints_evaluate_to_their_committed_rows(run, results):
    """Checkpoints written before the seam (state["sac"]) load as actor only, and the first episodes of
    their committed 200-episode evaluation come out the same, row for row."""
    from sumo_svo.env import SVOEnv
    from sumo_svo.evaluate import rollout
    from sumo_svo.learned import LearnedPolicy, load_policy

    path = ROOT / "checkpoints" / run / "best.pt"
    committed = ROOT / "docs" / "results" / "seeds" / results / "eval-200.csv"  # named before the layouts were
    state, _ = ckpt.load(path)
    assert "sac" in state and "actor" not in state  # the old layout
    expected = list(csv.DictReader(line for line in open(committed) if not line.startswith("#")))[:2]
    scenario = run.split("-")[0]
    env = SVOEnv(EnvConfig(scenario=scenario, n_agents=20, spawn="sparse"))  # their layout
    try:
        net, cfg = load_policy(path, env=env)
        assert not any("critic" in k for k in net.state_dict())  # evaluation builds only what acts
        rows = rollout(env, LearnedPolicy(net, cfg.method), cfg.method, 2, 0, progress=False)
    finally:
        env.close()
    # The outcomes must match exactly. The mean speed is held to 0.05 points, not 1e-3: on another machine
    # with the same versions (2026-12-22, an AMD EPYC where torch dispatches to AVX2) a 100-step closed loop's
    # mean speed moved by 0.002 points (89.9071 against 89.9093); with ATEN_CPU_CAPABILITY=default the same
    # machine gives the committed 89.9093 (docs/RESULTS.md, "Same seed, another machine").
    for got, want in zip(rows, expected):
        for key in ("success", "crash", "arrived", "collision", "offroad", "steps"):
            assert float(got[key]) == pytest.approx(float(want[key]), abs=1e-3), (run, got["episode"], key)
        assert float(got["speed"]) == pytest.approx(float(want["speed"]), abs=0.05), (run, got["episode"], "speed")


def test_cpu_drift_replays_a_committed_episode_under_each_setting(capsys):
    """scripts/cpu_drift.py (docs/RESULTS.md, "Same seed, another machine"): each setting replays in its own
    process with its variables set (torch reports the dispatch it was given) and the outcomes are the committed
    ones under both; a malformed setting is refused with the form to use."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("cpu_drift", ROOT / "scripts" / "cpu_drift.py")
    drift = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(drift)
    assert drift.parse_setting("native") == {}
    assert drift.parse_setting("A=1,GLIBC_TUNABLES=glibc.cpu.hwcaps=-AVX2,-FMA") == {
        "A": "1", "GLIBC_TUNABLES": "glibc.cpu.hwcaps=-AVX2,-FMA"}
    with pytest.raises(SystemExit, match="VAR=VALUE"):
        drift.parse_setting("ATEN_CPU_CAPABILITY")
    assert drift.main(["--episodes", "1", "--envs", "native", "ATEN_CPU_CAPABILITY=default"]) == 0
    table = [line for line in capsys.readouterr().out.splitlines() if line.startswith("| ")][1:]
    assert len(table) == 2 and table[1].split(" | ")[1] == "DEFAULT", table
    assert all(row.split(" | ")[2] == "1/1" for row in table), table  # outcomes exactly as committed


def test_a_section_only_another_learner_reads_defines_nothing_a_run_learns(tmp_path):
    """copo.* is read by CoPO's learner alone: changing it leaves a TrueSVO run's hash (resume check) and the
    sweep's recipe comparison alone, and changes CoPO's. The list agrees with the registry's learners."""
    from sumo_svo.experiments.grid import committed_differences
    from sumo_svo.methods import METHODS
    from sumo_svo.rl.copo import CoPO
    from sumo_svo.rl.learner import learner_class
    from sumo_svo.runs import LEARNER_SECTIONS, config_hash

    assert set(LEARNER_SECTIONS["copo"]) == {m.name for m in METHODS.values() if issubclass(learner_class(m), CoPO)}
    for method, moves in (("truesvo", False), ("macad", False), ("copo", True)):
        a, b = tiny(method, 10), tiny(method, 10)
        b.copo.lcf_update_every = a.copo.lcf_update_every + 7
        assert (config_hash(a) != config_hash(b)) is moves, method
        folder = tmp_path / method
        folder.mkdir()
        (folder / "best.pt").write_bytes(b"")
        (folder / "config.json").write_text(json.dumps(a.to_dict()))
        learned, _ = committed_differences(folder, b)
        assert bool(learned) is moves, (method, learned)
