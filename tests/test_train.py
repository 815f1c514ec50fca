import json
import signal
import subprocess
import sys
import time

import pytest
import torch

from sumo_svo import checkpoint as ckpt
from sumo_svo.config import ConfigError, EnvConfig, ModelConfig, SACConfig, TrainConfig
from sumo_svo.metrics import read_rows
from sumo_svo.errors import OutputDirLockedError
from sumo_svo.rl.trainer import Trainer
from sumo_svo.runs import RunLock

pytestmark = pytest.mark.sumo
TINY_SET = ["model.d_vehicle=12", "model.d_svo=4", "model.point_hidden=8", "model.heads=2", "model.head_hidden=32",
            "sac.learning_starts=60", "sac.batch_size=32", "sac.buffer_size=5000", "env.horizon=20", "eval_episodes=2",
            "eval_agents=4", "checkpoint_every=25"]


def tiny_config(steps: int, **kw) -> TrainConfig:
    cfg = TrainConfig(env=EnvConfig(scenario="bottleneck", n_agents=4, horizon=20),
                      model=ModelConfig(d_vehicle=12, d_svo=4, point_hidden=8, heads=2, head_hidden=32),
                      sac=SACConfig(learning_starts=60, batch_size=32, buffer_size=5000),
                      total_steps=steps, eval_every=0, eval_episodes=2, eval_agents=4, checkpoint_every=25, seed=3, **kw)
    return cfg


def cli(*args, **kw):
    return subprocess.run([sys.executable, "-m", "sumo_svo.cli", *args], capture_output=True, text=True, **kw)


def test_train_cli_crosses_the_first_update_and_writes_its_outputs(tmp_path):
    out = tmp_path / "run"
    sets = [x for s in TINY_SET for x in ("--set", s)]
    proc = cli("train", "--scenario", "bottleneck", "--agents", "4", "--steps", "70", "--out", str(out), "--quiet", *sets)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout.strip().splitlines()[-1])
    assert summary["step"] == 70 and summary["updates"] > 0
    rows = read_rows(out / "train.csv")
    assert len(rows) >= 3 and rows[-1]["updates"] != "0" and rows[-1]["critic_loss"] != ""
    assert len(read_rows(out / "eval.csv")) == 2
    final = (out / "final.pt").read_bytes()
    again = cli("train", "--scenario", "bottleneck", "--agents", "4", "--steps", "70", "--out", str(out), "--quiet", "--resume", *sets)
    assert again.returncode == 0 and "is complete at 70 decisions" in again.stderr, again.stderr  # make train-* run twice
    assert (out / "final.pt").read_bytes() == final and len(read_rows(out / "eval.csv")) == 2
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["method"] == "truesvo" and cfg["total_steps"] == 70 and cfg["sac"]["learning_starts"] == 60
    for name in ("best.pt", "final.pt", ckpt.latest(out).name):
        ckpt.load(out / name)
    ev = tmp_path / "eval.csv"
    proc = cli("eval", "--checkpoint", str(out / "final.pt"), "--scenario", "merge", "--allow-other-scenario", "--episodes", "2",
               "--agents", "5", "--csv", str(ev), "--set", "horizon=10", "--quiet")
    assert proc.returncode == 0, proc.stderr
    assert len(read_rows(ev)) == 2 and "success" in proc.stdout
    assert {r["neighbour_svo"] for r in read_rows(ev)} == {"true"}  # the method's training source by default
    # The value-of-information report: the same episodes for every source, intervals, the yielding table.
    voi = tmp_path / "voi"
    proc = cli("voi", "--checkpoint", str(out / "final.pt"), "--scenario", "bottleneck", "--episodes", "2", "--agents", "6",
               "--sources", "true", "noise", "constant:0.5", "--out", str(voi), "--set", "horizon=40", "--resamples", "200", "--quiet")
    assert proc.returncode == 0, proc.stderr
    assert "`noise`" in proc.stdout and "lower SVO passes first" in proc.stdout
    assert {r["neighbour_svo"] for r in read_rows(voi / "eval-noise.csv")} == {"noise"}
    assert [r["seed"] for r in read_rows(voi / "eval-true.csv")] == [r["seed"] for r in read_rows(voi / "eval-noise.csv")]
    assert {r["conflict"] for r in read_rows(voi / "agents-true.csv")} == {"neck"}
    numbers = json.loads((voi / "voi.json").read_text())
    assert set(numbers["sources"]) == {"true", "noise", "constant:0.5"} and "success_diff" in numbers["sources"]["noise"]
    again = cli("voi", "--checkpoint", str(out / "final.pt"), "--scenario", "bottleneck", "--out", str(voi),
                "--sources", "true", "noise", "--from-csv", "--resamples", "200")
    assert again.returncode == 0 and again.stdout.count("\n| `") >= 4, again.stderr
    bad = cli("eval", "--checkpoint", str(out / "final.pt"), "--episodes", "1", "--neighbour-svo", "constant:7")
    assert bad.returncode == 2 and "X must be a number in [0, 1]" in bad.stderr and "Traceback" not in bad.stderr


def test_save_and_load_give_identical_actions(tmp_path):  # K1
    from sumo_svo.env import SVOEnv
    from sumo_svo.tensors import policy_inputs as to_torch
    from sumo_svo.learned import load_policy

    t = Trainer(tiny_config(80), tmp_path / "r", progress=False)
    t.run()
    env = SVOEnv(EnvConfig(scenario="bottleneck", n_agents=10))
    try:
        obs, _ = env.reset(seed=11)
        a, _ = load_policy(tmp_path / "r" / "final.pt", env=env)
        b, _ = load_policy(tmp_path / "r" / "final.pt", env=env)
        batch = to_torch(obs, "truesvo", torch.device("cpu"))
        assert torch.equal(a.act(batch, deterministic=True), b.act(batch, deterministic=True))
        state, _ = ckpt.load(tmp_path / "r" / "final.pt")
        assert all(torch.equal(state["actor"][k], v) for k, v in a.state_dict().items())  # only the actor is loaded
        assert set(a.state_dict()) == set(state["actor"]) and not any("critic" in k for k in a.state_dict())
    finally:
        env.close()


def test_resume_mid_episode_continues_exactly(tmp_path):  # K2: N + save + resume + N == 2N straight
    straight = Trainer(tiny_config(90), tmp_path / "a", progress=False)
    straight.run()
    first = Trainer(tiny_config(47), tmp_path / "b", progress=False)  # stops in the middle of an episode
    first.run()
    state, _ = ckpt.load(ckpt.latest(tmp_path / "b"))
    assert len(state["episode_actions"]) > 0  # the interrupted episode was recorded
    resumed = Trainer(tiny_config(90), tmp_path / "b", resume=True, progress=False)
    assert resumed.step == 47
    resumed.run()
    a = straight.learner.policy.state_dict()
    b = resumed.learner.policy.state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert (resumed.step, resumed.episode, resumed.learner.updates) == (straight.step, straight.episode, straight.learner.updates)
    ids = [int(r["episode"]) for r in read_rows(tmp_path / "b" / "train.csv")]
    assert ids == list(range(len(ids))) and len(ids) == straight.episode


def test_resume_with_another_config_is_refused(tmp_path):  # I4
    Trainer(tiny_config(30), tmp_path / "r", progress=False).run()
    with pytest.raises(ConfigError, match=r"different configuration.*'method': \('truesvo', 'macad'\)"):
        Trainer(tiny_config(60, method="macad"), tmp_path / "r", resume=True, progress=False)
    with pytest.raises(ConfigError, match="already holds a run"):
        Trainer(tiny_config(60), tmp_path / "r", progress=False)


def test_output_folder_lock(tmp_path):  # M4
    lock = RunLock(tmp_path)
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        (tmp_path / ".lock").write_text(str(child.pid))
        with pytest.raises(OutputDirLockedError, match=f"locked by pid {child.pid}"):
            RunLock(tmp_path)
    finally:
        child.kill()
        child.wait()
    RunLock(tmp_path).release()  # the dead owner's lock is reclaimed
    lock.release()


def test_sigint_saves_a_checkpoint_and_exits(tmp_path):  # I1
    out = tmp_path / "run"
    sets = [x for s in TINY_SET for x in ("--set", s)]
    proc = subprocess.Popen([sys.executable, "-m", "sumo_svo.cli", "train", "--agents", "4", "--steps", "100000", "--out", str(out),
                             "--quiet", *sets], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        deadline = time.time() + 120
        while time.time() < deadline and not ((out / "train.csv").exists() and len(read_rows(out / "train.csv")) >= 2):
            time.sleep(0.2)
        proc.send_signal(signal.SIGINT)
        stdout, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    assert json.loads(stdout.strip().splitlines()[-1])["best_eval_success"] is None  # no evaluation yet: null, not -1
    state, manifest = ckpt.load(ckpt.latest(out))
    assert len(read_rows(out / "train.csv")) == manifest["episode"]
    assert not (out / ".lock").exists()


def test_bad_checkpoint_on_the_command_line(tmp_path):
    bad = tmp_path / "x.pt"
    bad.write_bytes(b"junk")
    proc = cli("eval", "--checkpoint", str(bad), "--episodes", "1")
    assert proc.returncode == 2 and "manifest" in proc.stderr
    proc = cli("eval", "--checkpoint", str(tmp_path / "none.pt"), "--episodes", "1")
    assert proc.returncode == 2 and "not found" in proc.stderr
    proc = cli("eval", "--checkpoint", str(bad), "--threads", "-1")
    assert proc.returncode != 0 and "--threads -1: give a count >= 1" in proc.stderr
    # No machine has a 100th CUDA device: refused here with or without CUDA ("not available" / "only N devices").
    proc = cli("train", "--device", "cuda:99", "--steps", "1", "--out", str(tmp_path / "r"))
    assert proc.returncode == 2 and "CUDA" in proc.stderr and "Traceback" not in proc.stderr


def test_every_checkpoint_boundary_writes_a_checkpoint_with_evaluations_on(tmp_path):
    # An evaluation between training episodes must not hide the training episode's length from the
    # checkpoint test (it reused env.t, the last evaluation episode's).
    cfg = tiny_config(150)
    cfg.eval_every, cfg.checkpoint_every, cfg.eval_episodes = 25, 25, 1
    Trainer(cfg, tmp_path / "r", progress=False).run()
    steps = sorted(int(p.stem.split("-")[1]) for p in (tmp_path / "r").glob("ckpt-*.pt"))
    assert len(steps) == 3 and steps[-1] == 150  # the last 3 are kept
    crossings = {s // 25 for s in steps[:-1]}
    assert len(crossings) == 2 and max(crossings) >= 4  # consecutive boundaries, none skipped


def test_best_pt_prefers_a_policy_that_moves_then_success(tmp_path):
    tr = Trainer(tiny_config(10), tmp_path / "r", progress=False)  # best_min_speed 40 (the default)
    chosen = []
    for step, success, speed in [(10, 86.9, 16.1), (20, 90.0, 20.0), (30, 48.8, 51.0), (40, 95.0, 35.0), (50, 60.0, 45.0), (60, 55.0, 80.0)]:
        tr.step = step
        if tr.consider_best(success, speed):
            chosen.append(step)
    assert chosen == [10, 20, 30, 50]  # a crawler only until something reaches the floor; then success
    assert json.loads((tmp_path / "r" / "best.json").read_text())["step"] == 50
    tr.close()
    # A checkpoint written before best_speed was kept in the state: it is read back from eval.csv at best.pt's step.
    legacy = Trainer(tiny_config(10), tmp_path / "r", resume=False, force=True, progress=False)
    blank = dict.fromkeys(legacy.eval_log.columns, 0)
    for episode, step, speed in [(0, 50, 44.0), (1, 50, 46.0), (0, 60, 99.0)]:
        legacy.eval_log.write(blank | {"episode": episode, "train_step": step, "speed": speed})
    assert legacy._logged_best_speed() == 45.0
    legacy.close()
    with pytest.raises(ConfigError, match="best_min_speed"):
        TrainConfig(best_min_speed=120.0).validate()
    assert TrainConfig.from_saved({"seed": 1}).best_min_speed == 0.0  # saved before the floor: success alone
