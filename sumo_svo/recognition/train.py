"""Train the recognition network on a collected dataset (supervised regression of the neighbours' SVOs).

Loss: the mean squared error over all valid (agent, neighbour) pairs of a batch (the authors
back-propagate its square root; the minimiser is the same). Adam, lr 3e-4, batch 128. The static
polyline encoder is trained with the network (not taken from the decision policy), so the recognition
network depends only on the dataset.

Validation: a share of the dataset's *episodes* is held out (never single steps of an episode that is
also trained on). Every `eval_every` updates: the validation error (mean |phi_hat - phi| over valid
pairs, and the squared error), a row of `train.csv`, a checkpoint (`latest.pt`) and, on a new best
validation error, `best.pt`. Training stops at the budget or after `patience` validations without a new
best. `resume=True` continues from `latest.pt` exactly (counters, optimiser, RNG states).
"""
from __future__ import annotations

import dataclasses

import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

from .. import checkpoint as ckpt
from ..config import ConfigError, RecognitionTrainConfig
from ..metrics import CsvLog, run_metadata, truncate_rows
from ..nn.recognition import RecognitionNetwork
from ..runs import StopFlag
from ..tensors import observation_tensors
from .dataset import fingerprint, load_dataset

TRAIN_COLUMNS = ["validation", "updates", "samples", "train_mse", "val_mae", "val_mse", "best_val_mae", "wall_s", "samples_per_s"]
from .load import RECOG_KIND, load_recognition  # noqa: F401 (re-exported)


def batch_to_torch(data: dict[str, np.ndarray], rows: np.ndarray, device: torch.device) -> dict[str, torch.Tensor]:
    """Network inputs and targets for dataset rows."""
    out = observation_tensors(data, device, rows)
    out["own_svo"] = torch.as_tensor(data["own_svo"][rows], device=device).float()
    if "target_svo" in data:
        out["target_svo"] = torch.as_tensor(data["target_svo"][rows], device=device).float()
        out["target_mask"] = torch.as_tensor(data["target_mask"][rows], device=device)
    return out


def split_episodes(episodes: np.ndarray, fraction: float, seed: int) -> np.ndarray:
    """(n,) bool: the rows whose episode is held out for validation (a seeded share of the episodes)."""
    unique = np.unique(episodes)
    k = max(1, int(round(fraction * len(unique))))
    if k >= len(unique):
        raise ConfigError(f"the dataset has {len(unique)} episodes: too few to hold out {fraction:.0%} and train on the rest")
    held = np.random.default_rng(seed).permutation(unique)[:k]
    return np.isin(episodes, held)


def constant_baselines(data: dict[str, np.ndarray], train: np.ndarray, val: np.ndarray) -> dict[str, float]:
    """Validation MAE of predicting 0.5 everywhere (chance for U[0, 1]: 0.25) and of the best constant
    (the median of the training targets, which minimises the absolute error)."""
    tv, tm = data["target_svo"].astype(np.float64), data["target_mask"]
    train_t, val_t = tv[train][tm[train]], tv[val][tm[val]]
    median = float(np.median(train_t))
    return {"chance_0.5": float(np.abs(val_t - 0.5).mean()), "best_constant": median,
            "best_constant_mae": float(np.abs(val_t - median).mean())}


def masked_errors(pred: torch.Tensor, batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """(sum of squared errors, sum of absolute errors, pair count) over the valid pairs."""
    m = batch["target_mask"]
    diff = (pred - batch["target_svo"])[m]
    return (diff ** 2).sum(), diff.abs().sum(), m.sum()


class RecognitionTrainer:
    def __init__(self, cfg: RecognitionTrainConfig, data_dir: str | Path, out: str | Path, resume: bool = False,
                 progress: bool = True):
        from ..runs import locked_setup

        self.cfg = cfg.validate()
        self.out = Path(out)
        self.progress = progress
        self.lock = locked_setup(self.out, lambda: self._setup(Path(data_dir), resume))

    def _setup(self, data_dir: Path, resume: bool) -> None:
        from ..config import EnvConfig
        from ..features import FeatureBuilder
        from ..scenario import load_scenario

        cfg = self.cfg
        if cfg.threads:
            torch.set_num_threads(cfg.threads)
        self.device = torch.device(cfg.device)
        self.data, self.dataset = load_dataset(data_dir)
        env_cfg = EnvConfig.from_saved(self.dataset["env"])
        self.vehicle = dataclasses.asdict(env_cfg.vehicle)  # how the collected agents moved (vehicle.control)
        scenario = load_scenario(env_cfg.scenario, env_cfg.events, env_cfg.observation)
        self.static_table = FeatureBuilder(scenario, env_cfg.observation, env_cfg.vehicle).static_table()
        obs = env_cfg.observation
        self.observation = {"perception_range": obs.perception_range, "history": obs.history,
                            "max_vehicles": obs.max_vehicles, "static": obs.max_map_elements + obs.max_route_elements}
        table = {k: torch.as_tensor(v) for k, v in self.static_table.items()}
        torch.manual_seed(cfg.seed)
        self.net = RecognitionNetwork(cfg.model, table, obs.perception_range, obs.history).to(self.device)
        self.opt = torch.optim.Adam(self.net.parameters(), lr=cfg.lr)
        self.val = split_episodes(self.data["episode"], cfg.val_fraction, cfg.seed)
        self.train_rows = np.flatnonzero(~self.val)
        self.val_rows = np.flatnonzero(self.val)
        self.baselines = constant_baselines(self.data, ~self.val, self.val)
        self.rng = np.random.default_rng(cfg.seed)
        self.updates, self.validations, self.best, self.since_best = 0, 0, float("inf"), 0
        self.run_sq, self.run_n = 0.0, 0.0  # the training error's sums since the last validation
        previous = self.out / "latest.pt"
        meta = run_metadata(config=cfg.to_dict(), dataset=str(data_dir), scenario=self.dataset["scenario"],
                            decision=self.dataset["decision"], baselines=self.baselines)
        if resume and previous.exists():
            self._resume(previous, data_dir)
            truncate_rows(self.out / "train.csv", lambda r: int(r["updates"]) <= self.updates)
        elif (self.out / "train.csv").exists() and not resume:
            raise ConfigError(f"{self.out} already holds a recognition run: pass --resume to continue it or use another --out")
        ckpt.atomic_write_bytes(self.out / "config.json", json.dumps(cfg.to_dict(), indent=2, sort_keys=True).encode())
        self.log = CsvLog(self.out / "train.csv", TRAIN_COLUMNS, meta, resume=resume and previous.exists())

    def _manifest(self) -> dict:
        return {"kind": RECOG_KIND, "model": self.cfg.model.__dict__, "config": self.cfg.to_dict(),
                "scenario": self.dataset["scenario"], "decision": self.dataset["decision"],
                "dataset": {"samples": self.dataset["samples"], "seed": self.dataset["seed"],
                            "episodes": self.dataset["episodes"], "actions": self.dataset["actions"],
                            "fingerprint": fingerprint(self.dataset), "versions": self.dataset.get("versions")},
                "observation": self.observation, "vehicle": self.vehicle, "updates": self.updates, "best_val_mae": self.best,
                "baselines": self.baselines, "val_episodes": int(len(np.unique(self.data["episode"][self.val])))}

    def _save(self, name: str, full: bool) -> None:
        state = {"model": self.net.state_dict()}
        if full:
            state.update(opt=self.opt.state_dict(), updates=self.updates, validations=self.validations, best=self.best,
                         since_best=self.since_best, run_sq=self.run_sq, run_n=self.run_n,
                         numpy_rng=json.dumps(self.rng.bit_generator.state),
                         torch_rng=torch.get_rng_state())
        path = ckpt.save(self.out / name, state, self._manifest())
        ckpt.load(path)  # verify

    def _resume(self, path: Path, data_dir: Path) -> None:
        state, manifest = ckpt.load(path)
        if manifest.get("kind") != RECOG_KIND or manifest["model"] != self.cfg.model.__dict__:
            raise ckpt.IncompatibleCheckpointError(f"{path}: saved with another recognition model ({manifest.get('model')}); "
                                                   "use another --out or the saved --variant/--model")
        if manifest["decision"]["sha256"] != self.dataset["decision"]["sha256"] or manifest["scenario"] != self.dataset["scenario"]:
            raise ckpt.IncompatibleCheckpointError(f"{path}: trained on another dataset (scenario or decision checkpoint); "
                                                   "use another --out")
        learned, here = (manifest.get("dataset") or {}).get("fingerprint"), fingerprint(self.dataset)
        if learned and learned != here:  # the same policy's episodes, other samples: collected again (another
            # SAMPLES, or another CPU: docs/RESULTS.md, "Same seed, another machine"); a resumed run would go on
            # learning other data than its first updates saw, and its network would record only the second
            raise ckpt.IncompatibleCheckpointError(
                f"{path}: trained on other samples than {data_dir} holds (dataset fingerprint {learned[:12]}, "
                f"the data's {here[:12]}): resume on the dataset it learned, or train anew with another --out")
        self.net.load_state_dict(state["model"])
        self.opt.load_state_dict(state["opt"])
        self.updates, self.validations = int(state["updates"]), int(state["validations"])
        self.best, self.since_best = float(state["best"]), int(state["since_best"])
        self.run_sq, self.run_n = float(state.get("run_sq", 0.0)), float(state.get("run_n", 0.0))  # older: 0
        self.rng.bit_generator.state = json.loads(state["numpy_rng"])
        torch.set_rng_state(state["torch_rng"])
        print(f"[sumo-svo] resumed {path}: {self.updates} updates, best validation MAE {self.best:.4f}", file=sys.stderr)

    @torch.no_grad()
    def validate(self, batch: int = 1024) -> tuple[float, float]:
        """(MAE, MSE) over all valid pairs of the validation episodes."""
        self.net.eval()
        sq = ab = n = 0.0
        for start in range(0, len(self.val_rows), batch):
            b = batch_to_torch(self.data, self.val_rows[start:start + batch], self.device)
            s, a, c = masked_errors(self.net(b), b)
            sq, ab, n = sq + float(s), ab + float(a), n + float(c)
        self.net.train()
        return ab / max(n, 1), sq / max(n, 1)

    def _update(self) -> None:
        cfg = self.cfg
        rows = self.train_rows[self.rng.integers(0, len(self.train_rows), cfg.batch_size)]
        b = batch_to_torch(self.data, rows, self.device)
        sq, _, n = masked_errors(self.net(b), b)
        loss = sq / n.clamp(min=1)
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        self.opt.step()
        self.updates += 1
        self.run_sq, self.run_n = self.run_sq + float(sq.detach()), self.run_n + float(n)

    def _validation(self, t0: float, u0: int) -> tuple[float, float]:
        """Validate, log a row of train.csv, save best.pt (on a new best) and latest.pt; (MAE, samples/s)."""
        cfg = self.cfg
        mae, mse = self.validate()
        self.validations += 1
        improved = mae < self.best
        if improved:
            self.best, self.since_best = mae, 0
        else:
            self.since_best += 1
        wall = time.perf_counter() - t0
        rate = (self.updates - u0) * cfg.batch_size / max(wall, 1e-9)
        self.log.write({"validation": self.validations, "updates": self.updates, "samples": self.updates * cfg.batch_size,
                        "train_mse": self.run_sq / max(self.run_n, 1), "val_mae": mae, "val_mse": mse,
                        "best_val_mae": self.best, "wall_s": wall, "samples_per_s": rate})
        self.run_sq, self.run_n = 0.0, 0.0
        if improved:
            self._save("best.pt", full=False)
        self._save("latest.pt", full=True)
        return mae, rate

    @property
    def stopped_early(self) -> bool:
        return self.since_best >= self.cfg.patience

    def run(self) -> dict:
        """Train to the budget or the early stop. SIGINT/SIGTERM: the update in hand finishes, latest.pt is
        written there and KeyboardInterrupt raised (resumable, exactly); a second Ctrl-C stops at once and
        keeps the last consistent latest.pt."""
        from tqdm import tqdm

        cfg = self.cfg
        bar = tqdm(total=cfg.updates, initial=self.updates, disable=not self.progress, unit="upd", dynamic_ncols=True,
                   mininterval=0.5 if sys.stderr.isatty() else 30.0)
        t0, u0 = time.perf_counter(), self.updates
        try:
            with StopFlag("update") as stop:
                while self.updates < cfg.updates and not self.stopped_early and not stop.requested:
                    self._update()
                    bar.update(1)
                    if self.updates % cfg.eval_every == 0 or self.updates == cfg.updates:
                        mae, rate = self._validation(t0, u0)
                        bar.set_postfix(val_mae=f"{mae:.4f}", best=f"{self.best:.4f}",
                                        chance=f"{self.baselines['chance_0.5']:.3f}", sps=f"{rate:.0f}", refresh=False)
                if stop.requested and self.updates < cfg.updates and not self.stopped_early:  # a graceful stop: the
                    # state is whole between two updates (a request that came with the last update changes nothing)
                    self._save("latest.pt", full=True)
                    print(f"\n[sumo-svo] stopped at {self.updates} updates; latest.pt written, --resume continues",
                          file=sys.stderr)
                    raise KeyboardInterrupt
        finally:
            bar.close()
            self.log.close()
            self.lock.release()
        return {"updates": self.updates, "best_val_mae": self.best, "stopped_early": self.stopped_early, **self.baselines}
