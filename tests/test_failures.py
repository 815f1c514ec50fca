"""Write failures and bad flags: one clear line, exit code 2, no torn rows, no lost networks."""
import errno
import json

import numpy as np
import pytest

from sumo_svo import checkpoint as ckpt
from sumo_svo.cli import main
from sumo_svo.config import ConfigError, EnvConfig, TrainConfig, apply_overrides
from sumo_svo.errors import WriteFailedError
from sumo_svo.metrics import CsvLog, MetricsWriteError, read_rows


class HalfWriter:
    """A file handle that writes the first half of the next write, then fails as a full disk does."""

    def __init__(self, fh, after: int = 0):
        self.fh, self.after = fh, after

    def write(self, data):
        if self.after > 0:
            self.after -= 1
            return self.fh.write(data)
        self.fh.write(data[: len(data) // 2])
        self.fh.flush()
        raise OSError(errno.ENOSPC, "No space left on device")

    def __getattr__(self, name):
        return getattr(self.fh, name)


def test_a_failed_row_is_cut_back_to_the_last_complete_one(tmp_path):
    path = tmp_path / "m.csv"
    log = CsvLog(path, ["a", "b"], {})
    log.write({"a": 1, "b": "x"})
    log._fh = HalfWriter(log._fh)
    with pytest.raises(MetricsWriteError, match=r"cannot write .*m.csv \(it needed \d+ bytes\): No space left"):
        log.write({"a": 2, "b": "a long value that will be torn " * 3})
    assert path.read_text().endswith("\n")
    assert read_rows(path) == [{"a": "1", "b": "x"}]
    with pytest.raises(MetricsWriteError, match="closed after a failed write"):
        log.write({"a": 3, "b": "y"})
    log.close()


@pytest.mark.sumo
def test_rollout_on_a_full_disk_is_one_line_and_exit_2(tmp_path, monkeypatch, capsys):
    real_open = CsvLog.__init__

    def failing_init(self, *args, **kw):
        real_open(self, *args, **kw)
        if self.path.name == "ag.csv":
            self._fh = HalfWriter(self._fh, after=30)

    monkeypatch.setattr(CsvLog, "__init__", failing_init)
    code = main(["rollout", "--scenario", "bottleneck", "--episodes", "3", "--agents", "20", "--quiet",
                 "--csv", str(tmp_path / "ep.csv"), "--agents-csv", str(tmp_path / "ag.csv"), "--set", "horizon=10"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "cannot write" in err[0] and "ag.csv" in err[0] and "bytes" in err[0]
    assert (tmp_path / "ag.csv").read_text().endswith("\n")  # never a torn row
    assert len(read_rows(tmp_path / "ag.csv")) == 30  # the 30 rows written before the disk filled


@pytest.mark.sumo
def test_training_keeps_the_networks_when_the_replay_memory_cannot_be_saved(tmp_path, monkeypatch):
    from sumo_svo.rl import trainer as trainer_mod
    from tests.test_train import tiny_config

    def full_disk(path, arr, *a, **kw):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(trainer_mod.np, "save", full_disk)
    out = tmp_path / "r"
    t = trainer_mod.Trainer(tiny_config(80), out, progress=False)
    with pytest.raises(WriteFailedError, match=r"cannot write .*buffer \(it needed .*No space left"):
        t.run()
    latest = ckpt.latest(out)
    state, manifest = ckpt.load(latest)  # the networks survived, verified
    assert manifest["replay_memory"].startswith("not saved") and state["buffer_step"] == -1
    assert not (out / "buffer.tmp").exists() and not (out / ".lock").exists()
    monkeypatch.undo()
    resumed = trainer_mod.Trainer(tiny_config(80), out, resume=True, progress=False)  # refills the memory
    assert resumed.step == manifest["step"] and len(resumed.buffer) == 0
    assert resumed.run()["step"] == 80


@pytest.mark.sumo
@pytest.mark.parametrize("argv,needle", [
    (["rollout", "--episodes", "0"], "--episodes 0: need at least 1"),
    (["rollout", "--episodes", "-3"], "--episodes -3: need at least 1"),
    (["rollout", "--agents", "-2"], "--agents -2"),
    (["rollout", "--seed", "-1"], "--seed -1"),
    (["rollout", "--background", "-5"], "--background -5"),
    (["rollout", "--set", "horizon=abc"], "horizon is an int"),
    (["rollout", "--set", "reward.speed=fast"], "reward.speed is a float"),
    (["rollout", "--set", "gui=3"], "gui is a bool"),
    (["eval", "--checkpoint", "x.pt", "--episodes", "0"], "--episodes 0: need at least 1"),
    (["train", "--steps", "0", "--out", "never"], "total_steps=0"),
    (["train", "--set", "sac.batch_size=1.5", "--out", "never"], "sac.batch_size is an int"),
])
def test_bad_flags_are_refused_with_one_line(argv, needle, capsys):
    code = main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and needle in err[0], err


def test_set_values_are_checked_against_their_field_types():
    assert apply_overrides(EnvConfig(), ["reward.speed=1"]).reward.speed == 1.0  # ints widen to floats
    assert apply_overrides(EnvConfig(), ["n_agents=null"]).n_agents is None  # optional fields take null
    assert apply_overrides(EnvConfig(), ["spawn_speed=[0, 2]"]).spawn_speed == (0.0, 2.0)
    assert apply_overrides(TrainConfig(), ["env.reward.neighbour_distance=20"]).env.reward.neighbour_distance == 20.0
    with pytest.raises(ConfigError, match="spawn_speed is a tuple"):
        apply_overrides(EnvConfig(), ["spawn_speed=3"])
    with pytest.raises(ConfigError, match="n_agents is an int"):
        apply_overrides(EnvConfig(), ["n_agents=true"])  # a bool is not an int here


@pytest.mark.parametrize("config, item, hint", [
    (TrainConfig, "reward.speed=0.1", "--set env.reward.speed=0.1"),  # train: environment keys under env.
    (TrainConfig, "horizon=60", "--set env.horizon=60"),
    (EnvConfig, "env.horizon=60", "--set horizon=60"),  # eval/rollout: no env. prefix
    (TrainConfig, "sac.lrr=1e-4", "did you mean sac.lr?"),  # a typo: the nearest field
    (TrainConfig, "env.reward.sped=0.1", "did you mean env.reward.speed?"),
    (EnvConfig, "nothing.like.it=1", "its fields: scenario, "),
])
def test_a_wrong_set_key_says_which_key_exists(config, item, hint):
    with pytest.raises(ConfigError) as err:
        apply_overrides(config(), [item])
    assert hint in str(err.value), err.value


@pytest.mark.sumo  # builds an SVOEnv
def test_validate_never_changes_the_callers_config():
    cfg = EnvConfig(scenario="bottleneck")
    resolved = cfg.validate()
    assert cfg.reward.neighbour_distance is None and resolved.reward.neighbour_distance == 15.0
    train = TrainConfig()
    assert train.validate().env.reward.neighbour_distance == 15.0 and train.env.reward.neighbour_distance is None
    from sumo_svo.env import SVOEnv

    mine = EnvConfig(scenario="merge", n_agents=3)
    env = SVOEnv(mine, horizon=7)
    try:
        assert env.cfg.horizon == 7 and mine.horizon == 100 and json.dumps(mine.to_dict())
    finally:
        env.close()
    with pytest.raises(ConfigError, match=r"unknown environment option\(s\) \['hoizon'\]"):
        SVOEnv(mine, hoizon=7)
    assert np.isfinite(resolved.decision_dt)


def test_errors_survive_pickling_from_worker_processes():
    import pickle

    from sumo_svo.errors import CheckpointCorruptError

    w = pickle.loads(pickle.dumps(WriteFailedError("/x/y", 123, OSError(errno.ENOSPC, "No space left on device"))))
    assert "cannot write /x/y (it needed 123 bytes): No space left" in str(w)
    c = pickle.loads(pickle.dumps(CheckpointCorruptError("/a.pt", "SHA-256 differs")))
    assert str(c) == "checkpoint /a.pt is corrupt: SHA-256 differs"
    m = pickle.loads(pickle.dumps(MetricsWriteError("cannot write", "/m.csv")))
    assert "cannot write" in str(m)


def test_string_fields_take_the_text_as_typed():
    assert apply_overrides(EnvConfig(), ["svo=0.3"]).svo == "0.3"
    with pytest.raises(ConfigError, match="decision_dt=0.25, control_dt=0"):
        apply_overrides(EnvConfig(), ["control_dt=0"]).validate()
    with pytest.raises(ConfigError, match=r"spawn_speed=\[1.0\]: give \[low, high\]"):
        apply_overrides(EnvConfig(), ["spawn_speed=[1]"]).validate()
