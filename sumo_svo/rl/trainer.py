"""The training loop of the decision policy (stage 1), its checkpoints, resume and evaluation.

One process, one libsumo simulation: training episodes and the periodic deterministic evaluation
share the environment (evaluation runs between training episodes, on fixed seeds). Every decision
adds the transitions of all live agents to one replay buffer; `updates_per_step` updates of the method's
learner follow. The loop names no algorithm: the learner (rl/learner.py) comes from the method's entry.

Outputs in the run folder: `config.json` (the resolved TrainConfig), `train.csv` (one row per
training episode), `eval.csv` (one row per evaluation episode), `ckpt-<step>.pt` + `.json`
(checkpoints; the last few are kept), `latest`, `best.pt` (the policy of the best evaluation so far: see TrainConfig.best_min_speed),
`final.pt`, `buffer/` (the replay memory at the last checkpoint, when `save_buffer`).

Interruption: SIGINT/SIGTERM finish the current decision, write a checkpoint, flush the CSVs, close
SUMO and exit (a second SIGINT aborts at once). `--resume` continues from `latest`: counters, RNG
states, optimisers and the replay memory come back; the interrupted episode is replayed from its start
(training episode k always uses seed `seed + k`).
"""
from __future__ import annotations

import copy
import dataclasses
import json
import os
import shutil
import sys
import time
from pathlib import Path

import numpy as np
import torch

from .. import checkpoint as ckpt
from ..config import ConfigError, TrainConfig, validated
from ..env import SVOEnv
from ..errors import OutputDirLockedError, WriteFailedError
from ..evaluate import EPISODE_COLUMNS, episode_row, run_episode
from ..metrics import CsvLog, best_key, read_rows, run_metadata, truncate_rows
from ..learned import LearnedPolicy
from ..methods import get_method
from ..runs import BOOKKEEPING, StopFlag, config_diff, config_hash, learned_config, locked_setup  # noqa: F401 (BOOKKEEPING: re-export)
from .buffer import ReplayBuffer
from ..tensors import policy_inputs, resolve_device
from ..svo_sources import parse_ego
from .learner import build_learner, ego_spec, ego_values

TRAIN_COLUMNS = EPISODE_COLUMNS + ["train_step", "updates"]
"""train.csv's columns before the learner's own (its `loss_names`)."""
EVAL_COLUMNS = EPISODE_COLUMNS + ["train_step"]
EVAL_SEED_BASE = 1_000_000
KEEP_CHECKPOINTS = 3
EXTRAS_STREAM = 0xE7


class Trainer:
    def __init__(self, cfg: TrainConfig, out: str | Path, resume: bool = False, force: bool = False, progress: bool = True):
        self.method = get_method(cfg.method)  # the registry checks the name, before anything is written
        self.cfg = copy.deepcopy(validated(cfg))  # the CLI validated it already: scenario.toml is read once
        self.out = Path(out)
        self.progress = progress
        self.lock = locked_setup(self.out, lambda: self._setup(resume, force))

    # -------------------------------------------------------------- set-up and resume
    def _setup(self, resume: bool, force: bool) -> None:
        cfg = self.cfg
        self.device = resolve_device(cfg.device)  # before any environment starts
        if cfg.threads:
            torch.set_num_threads(cfg.threads)
        torch.manual_seed(cfg.seed)
        ckpt.clean_temp_files(self.out)
        self.env = SVOEnv(cfg.env)
        self.learner = build_learner(self.method, cfg, self.env.features.static_table(), self.device)
        self.buffer = ReplayBuffer(cfg.sac.buffer_size, cfg.env.observation, self.method, self.learner.transition_fields)
        self._extras: dict[str, np.ndarray] = {}
        self._ego: np.ndarray | None = None
        self._replay_ego: np.ndarray | None = None
        self.rng = np.random.default_rng(cfg.seed)
        self.step = 0
        self.episode = 0
        self.best_success = -1.0
        self.best_speed = -1.0  # of the evaluation best.pt holds
        self.last_losses: dict[str, float] = {}
        self._replay: tuple[np.ndarray, np.ndarray] | None = None  # an interrupted episode to replay on resume
        self._episode_actions: list[np.ndarray] = []
        self._rows = np.zeros(0, dtype=np.int64)
        previous = ckpt.latest(self.out) if resume else None
        if resume and previous is None:
            print(f"[sumo-svo] --resume: no checkpoint in {self.out} yet, starting afresh", file=sys.stderr)
        if previous is not None:
            self._resume(previous, force)
        elif (self.out / "train.csv").exists() and not resume and not force:
            raise ConfigError(f"{self.out} already holds a run: pass --resume to continue it or --force to overwrite it")
        ckpt.atomic_write_bytes(self.out / "config.json", json.dumps(cfg.to_dict(), indent=2, sort_keys=True).encode())
        meta = run_metadata(config=cfg.to_dict(), seed=cfg.seed, method=cfg.method, config_hash=config_hash(cfg))
        if previous is not None:  # rows written after the checkpoint belong to episodes that will be played again
            truncate_rows(self.out / "train.csv", lambda r: int(r["episode"]) < self.episode)
            truncate_rows(self.out / "eval.csv", lambda r: int(r["train_step"]) <= self.step)
        self.tb = None
        if cfg.tensorboard:
            try:
                from torch.utils.tensorboard import SummaryWriter
            except ImportError:
                raise ConfigError("tensorboard=true needs the tensorboard package: .venv/bin/pip install tensorboard") from None
            self.tb = SummaryWriter(str(self.out / "tb"))
        self.train_log = CsvLog(self.out / "train.csv", TRAIN_COLUMNS + list(self.learner.loss_names), meta,
                                resume=previous is not None)
        self.eval_log = CsvLog(self.out / "eval.csv", EVAL_COLUMNS, meta, resume=previous is not None)

    def _manifest_meta(self) -> dict:
        obs = self.cfg.env.observation
        return {"step": self.step, "episode": self.episode, "method": self.cfg.method, "learner": self.method.learner,
                "config_hash": config_hash(self.cfg),
                "config": self.cfg.to_dict(), "observation": dataclasses.asdict(obs), "action_dim": 2,
                "ego_input": ego_spec(self.learner)}

    def _resume(self, path: Path, force: bool) -> None:
        try:
            state, manifest = ckpt.load(path)
        except ckpt.CheckpointCorruptError as exc:
            fallback = self._previous_good(path)
            if fallback is None:
                raise
            print(f"[sumo-svo] warning: {exc}; resuming from {fallback.name} instead", file=sys.stderr)
            state, manifest = ckpt.load(fallback)
        # Hash the saved config as read today, so options added since (with their old meaning) compare equal.
        if not force:
            saved = TrainConfig.from_saved(manifest["config"])
            if config_hash(saved) != config_hash(self.cfg):
                diff = config_diff(learned_config(saved), learned_config(self.cfg))
                raise ConfigError(f"--resume with a different configuration (saved -> now: {diff}); "
                                  "pass the saved values with --set, or --force to resume anyway")
        try:
            self.learner.load_state_dict(state["learner"] if "learner" in state else state["sac"])  # "sac": before the seam
        except RuntimeError as exc:  # size mismatch: another architecture
            raise ckpt.IncompatibleCheckpointError(f"{path}: the saved networks do not fit this model config ({exc})") from None
        self.step, self.episode = int(state["step"]), int(state["episode"])
        self.best_success = float(state["best_success"])
        self.best_speed = float(state["best_speed"]) if "best_speed" in state else self._logged_best_speed()
        self.rng.bit_generator.state = json.loads(state["numpy_rng"])
        torch.set_rng_state(state["torch_rng"])
        buffer_dir = self.out / "buffer"
        if self.complete:
            pass  # nothing left to train: run() returns at once, so the replay memory is not read (GBs)
        elif state.get("buffer_step") == self.step and (buffer_dir / "meta.npy").exists():
            self.buffer.load_state({p.stem: np.load(p) for p in buffer_dir.glob("*.npy")})
            actions = state.get("episode_actions")
            if actions is not None and len(actions):
                self._replay = (actions.numpy(), state["episode_rows"].numpy().astype(np.int64))
                ego = state.get("episode_ego")
                self._replay_ego = ego.numpy() if ego is not None and len(ego) else None
        else:
            print("[sumo-svo] warning: no replay memory saved with this checkpoint; it refills from scratch", file=sys.stderr)
        print(f"[sumo-svo] resumed {path.name}: step {self.step}, episode {self.episode}, {len(self.buffer)} transitions", file=sys.stderr)

    def _previous_good(self, bad: Path) -> Path | None:
        for cand in sorted(self.out.glob("ckpt-*.pt"), reverse=True):
            if cand != bad:
                try:
                    ckpt.load(cand)
                    return cand
                except ckpt.CheckpointError:
                    continue
        return None

    # -------------------------------------------------------------- checkpoints
    def save_checkpoint(self, name: str | None = None, with_buffer: bool = True) -> Path:
        """The networks' checkpoint first (and `latest` pointed at it), then the replay memory. When the
        memory cannot be written (a full disk), the networks' checkpoint stays, its manifest says the
        memory was not saved (a resume then refills it, not exactly), the temp files go, and the write
        error is raised."""
        name = name or f"ckpt-{self.step:09d}.pt"
        if not (with_buffer and self.cfg.save_buffer):
            return self._write_checkpoint(name, buffer_saved=False, note="not kept")
        # `latest` keeps naming the previous checkpoint (whose replay memory is still buffer/) until this
        # one is complete, so a kill during the (GB) memory write still resumes exactly from the previous.
        self._write_checkpoint(name, buffer_saved=False, note="not saved (being written)", point_latest=False)
        try:
            self._save_buffer()
        except WriteFailedError as exc:
            self._write_checkpoint(name, buffer_saved=False, note=f"not saved: {exc}")
            raise
        return self._write_checkpoint(name, buffer_saved=True, note="buffer/")

    def _write_checkpoint(self, name: str, buffer_saved: bool, note: str, point_latest: bool = True) -> Path:
        state = {
            "learner": self.learner.state_dict(),
            "actor": self.learner.actor_state(),  # what evaluation loads (sumo_svo.learned)
            "step": self.step,
            "episode": self.episode,
            "best_success": self.best_success,
            "best_speed": self.best_speed,
            "numpy_rng": json.dumps(self.rng.bit_generator.state),
            "torch_rng": torch.get_rng_state(),
            "buffer_step": self.step if buffer_saved else -1,
            # The episode in progress (empty at episode boundaries): its actions so far and the buffer
            # rows of its agents' latest observations, to continue it exactly on resume.
            "episode_actions": torch.as_tensor(self._pending_actions()),
            "episode_rows": torch.as_tensor(self._rows if not self.env.done else np.zeros(0, dtype=np.int64)),
            # Its ego inputs as fixed at its start (CoPO's LCF moves with every update since).
            "episode_ego": torch.as_tensor(self._ego if (self._ego is not None and not self.env.done) else np.zeros(0)),
        }
        path = ckpt.save(self.out / name, state, self._manifest_meta() | {"replay_memory": note})
        ckpt.load(path)  # verify before pointing `latest` at it
        if name.startswith("ckpt-") and point_latest:
            ckpt.set_latest(self.out, name)
            for old in sorted(self.out.glob("ckpt-*.pt"))[:-KEEP_CHECKPOINTS]:
                old.unlink(missing_ok=True)
                old.with_suffix(".json").unlink(missing_ok=True)
        return path

    def _save_buffer(self) -> None:
        tmp = self.out / "buffer.tmp"
        data = self.buffer.state()
        needed = int(sum(v.nbytes for v in data.values()))
        try:
            tmp.mkdir(exist_ok=True)
            for k, v in data.items():
                np.save(tmp / f"{k}.npy", v)
        except OSError as exc:
            shutil.rmtree(tmp, ignore_errors=True)
            raise WriteFailedError(self.out / "buffer", needed, exc) from None
        final = self.out / "buffer"
        old = self.out / "buffer.old"
        if final.exists():
            os.replace(final, old)
        os.replace(tmp, final)
        if old.exists():
            shutil.rmtree(old, ignore_errors=True)

    # -------------------------------------------------------------- loop
    def evaluate(self) -> float:
        """Deterministic episodes on fixed seeds at eval_agents agents; rows go to eval.csv. Returns mean success."""
        cfg = self.cfg
        policy = LearnedPolicy(self.learner.acting_policy(), cfg.method, deterministic=True, device=self.device,
                               ego=parse_ego(ego_spec(self.learner)))
        rows = []
        for k in range(cfg.eval_episodes):
            res = run_episode(self.env, policy, EVAL_SEED_BASE + k, n_agents=cfg.eval_agents)
            row = episode_row(k, res, self.env.scenario.name, cfg.method, cfg.env.svo, policy.source.spec) | {"train_step": self.step}
            self.eval_log.write(row)
            rows.append(row)
        success = float(np.mean([r["success"] for r in rows]))
        if self.tb is not None:
            for key in ("success", "crash", "speed"):
                self.tb.add_scalar(f"eval/{key}", float(np.mean([r[key] for r in rows])), self.step)
        self.consider_best(success, float(np.mean([r["speed"] for r in rows])))
        return success

    def consider_best(self, success: float, speed: float) -> bool:
        """Write best.pt when this evaluation (mean success and speed, %) beats best.pt's: one fast enough
        (best_min_speed) beats one that is not, then the higher success wins."""
        floor = self.cfg.best_min_speed
        if best_key(success, speed, floor) <= best_key(self.best_success, self.best_speed, floor):
            return False
        self.best_success, self.best_speed = success, speed
        self.save_checkpoint("best.pt", with_buffer=False)
        return True

    def _logged_best_speed(self) -> float:
        """The mean speed of best.pt's evaluation from eval.csv, for checkpoints written before it was
        saved in their state (-1 when there is no best.pt yet)."""
        try:
            step = int(json.loads((self.out / "best.json").read_text())["step"])
        except (OSError, ValueError, KeyError):
            return -1.0
        speeds = [float(r["speed"]) for r in read_rows(self.out / "eval.csv") if int(r["train_step"]) == step]
        return float(np.mean(speeds)) if speeds else -1.0

    def run(self) -> dict:
        cfg, env = self.cfg, self.env
        if self.complete:
            self.close()  # resumed a finished run (e.g. `make train-bottleneck` again): nothing to do
            print(f"[sumo-svo] {self.out} is complete at {self.step} decisions (final.pt); pass a larger --steps "
                  "to train on", file=sys.stderr, flush=True)
            return {"step": self.step, "episode": self.episode, "stopped": False, "last_eval_success": None,
                    "best_eval_success": self.best_eval_success, "updates": self.learner.updates}
        from tqdm import tqdm

        bar = tqdm(total=cfg.total_steps, initial=self.step, disable=not self.progress, unit="dec", dynamic_ncols=True,
                   mininterval=0.5 if sys.stderr.isatty() else 30.0)
        t0, s0 = time.perf_counter(), self.step
        last_eval = None
        stopped = False
        with StopFlag() as stop:
            try:
                while self.step < cfg.total_steps and not stop.requested:
                    obs = self._start_episode()
                    while not env.done and self.step < cfg.total_steps and not stop.requested:
                        obs = self._decide_and_learn(obs)
                        bar.update(1)
                    if not env.done:
                        break  # budget reached or stop requested mid-episode: the checkpoint records it
                    self._log_episode()
                    self.episode += 1
                    bar.set_postfix(self._postfix(t0, s0, last_eval), refresh=False)
                    t = env.t  # this episode's length (evaluation episodes reuse the environment)
                    if cfg.eval_every and self.step // cfg.eval_every != (self.step - t) // cfg.eval_every:
                        last_eval = self.evaluate()
                    if self.step // cfg.checkpoint_every != (self.step - t) // cfg.checkpoint_every:
                        self.save_checkpoint()
                stopped = stop.requested
                self.save_checkpoint()
                if not stopped:
                    last_eval = self.evaluate()
                    self.save_checkpoint("final.pt", with_buffer=False)
            finally:
                bar.close()
                self.close()
        return {"step": self.step, "episode": self.episode, "stopped": stopped, "last_eval_success": last_eval,
                "best_eval_success": self.best_eval_success, "updates": self.learner.updates}

    @property
    def best_eval_success(self) -> float | None:
        """Mean success (%) of the evaluation best.pt holds; None before the first evaluation (not -1)."""
        return self.best_success if self.best_success >= 0 else None

    @property
    def complete(self) -> bool:
        """The run reached its budget and wrote final.pt (resuming it has nothing to do)."""
        return self.step >= self.cfg.total_steps and (self.out / "final.pt").exists()

    def _pending_actions(self) -> np.ndarray:
        """(T, n, 2) actions of the episode in progress, replayed on resume; (0, n, 2) between episodes
        (also before the first reset of a resumed process, when the environment has no agents yet)."""
        if self.env.done or not self._episode_actions:
            return np.zeros((0, self.env.n, 2))
        return np.array(self._episode_actions, dtype=np.float64)

    def _start_episode(self) -> dict[str, np.ndarray]:
        """Reset for training episode k (seed + k). After a resume in the middle of an episode, replay its
        recorded actions: the environment is deterministic, so this restores its state exactly."""
        env, buf = self.env, self.buffer
        obs, _ = env.reset(seed=self.cfg.seed + self.episode)
        self._episode_start = time.perf_counter()
        if self._replay is not None:
            actions, rows = self._replay
            self._replay = None
            for a in actions:
                obs = env.step(a).obs
            self._episode_actions, self._rows = list(actions), rows.copy()
        else:
            self._episode_actions = []
            self._rows = buf.start_episode(obs)
        # The learner's per-agent values of episode k come from a generator of (seed, k), so that a resumed
        # episode gets them again; an ego input (CoPO's coordination factors) follows from them.
        fields = self.learner.transition_fields
        self._extras = self.learner.episode_extras(env, np.random.default_rng([self.cfg.seed, self.episode, EXTRAS_STREAM])) if fields else {}
        self._ego = ego_values(self.learner, self._extras)
        if self._replay_ego is not None:  # the resumed episode goes on with the values it started with
            self._ego, self._replay_ego = self._replay_ego, None
        return obs

    def _decide_and_learn(self, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """One decision for all live agents, their transitions into the buffer, then the learner's updates."""
        cfg, env, buf, learner = self.cfg, self.env, self.buffer, self.learner
        live = np.flatnonzero(env.active)
        if buf.transitions < cfg.sac.learning_starts:
            actions = self.rng.uniform(-1.0, 1.0, (env.n, 2))
        else:
            actions = np.zeros((env.n, 2))
            ego = self._ego[live] if self._ego is not None else None
            actions[live] = learner.act(policy_inputs(obs, cfg.method, self.device, rows=live, ego=ego))
        res = env.step(actions)
        self._episode_actions.append(actions)
        buf.add_step(self._rows, actions, res, extras=self._extras or None)
        self.step += 1
        if buf.transitions >= cfg.sac.learning_starts and len(buf) >= cfg.sac.batch_size:
            for _ in range(cfg.sac.updates_per_step if self.step % cfg.sac.update_every == 0 else 0):
                self.last_losses = learner.update(buf.sample(cfg.sac.batch_size, self.rng, self.device))
        return res.obs

    def _log_episode(self) -> None:
        from ..evaluate import EpisodeResult

        res = EpisodeResult(self.cfg.seed + self.episode, self.env.episode_summary(), {}, time.perf_counter() - self._episode_start)
        row = episode_row(self.episode, res, self.env.scenario.name, self.cfg.method, self.cfg.env.svo, self.method.training_source)
        row.update(train_step=self.step, updates=self.learner.updates,
                   **{k: self.last_losses.get(k, float("nan")) for k in self.learner.loss_names})
        self.train_log.write(row)
        if self.tb is not None:
            for key in ("success", "crash", "speed", *self.learner.loss_names):
                if row[key] == row[key]:  # skip NaN (before the first update)
                    self.tb.add_scalar(f"train/{key}", row[key], self.step)
        self._recent = getattr(self, "_recent", [])[-19:] + [row]

    def _postfix(self, t0: float, s0: int, last_eval: float | None) -> dict:
        recent = getattr(self, "_recent", [])
        sps = (self.step - s0) / max(time.perf_counter() - t0, 1e-9)
        post = {"sps": f"{sps:.1f}", "succ": f"{np.mean([r['success'] for r in recent]):.0f}%",
                "crash": f"{np.mean([r['crash'] for r in recent]):.0f}%"}
        post.update({k: f"{self.last_losses[k]:.3f}" for k in self.learner.loss_names[:2] if k in self.last_losses})
        if last_eval is not None:
            post["eval"] = f"{last_eval:.0f}%"
        return post

    def close(self) -> None:
        if getattr(self, "tb", None) is not None:
            self.tb.close()
        for log in (getattr(self, "train_log", None), getattr(self, "eval_log", None)):
            if log is not None:
                log.close()
        if getattr(self, "env", None) is not None:
            self.env.close()
        self.lock.release()
