"""`recog:PATH` and `recog-mean:PATH`: neighbour SVOs estimated by a recognition network (Recog).

At every decision, one recognition forward over all live agents estimates the SVO of every learned agent
in each agent's view from the current 10-step window; the estimates replace the neighbours' SVO inputs
of the unchanged decision policy (the ego keeps its own true SVO: the method decides that slot).

`recog-mean:PATH` (beyond the paper) accumulates evidence over the episode: for each observer and target
agent, the running mean of all estimates so far replaces the current one.

Evaluation episodes must be held out from the network's dataset: an episode reset with a seed among those
the dataset was collected from (seeds `seed .. seed + episodes - 1` of its manifest, on the same scenario)
is refused, since the network has seen it (or its validation share has selected it).

The source also measures the recognition error as the paper defines it: at each step, the mean of
|phi_hat - phi| over all valid (observer, target) pairs of that step (of the estimates fed to the
policy); per episode, the mean of the per-step means (`episode_metrics`), and per step (`step_rows`).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from ..checkpoint import sha256
from ..config import ConfigError
from ..features import recognition_view
from ..metrics import recognition_errors
from ..svo_sources import fill_known, neighbour_slots, register_source
from ..tensors import observation_tensors



class RecognitionSource:
    """Fills the neighbour slots with a recognition network's estimates (see module docstring)."""

    def __init__(self, path: str, accumulate: bool = False, device: str = "cpu"):
        self.path = Path(path)
        if not self.path.exists():
            from ..svo_sources import accepted_forms

            raise ConfigError(f"neighbour SVO source 'recog{'-mean' if accumulate else ''}:{path}': no such recognition "
                              f"checkpoint; train one with `sumo-svo train-recog` (accepted forms: {', '.join(accepted_forms())})")
        self.accumulate = accumulate
        self.spec = f"recog{'-mean' if accumulate else ''}:{path}"
        self.fingerprint = sha256(self.path)
        """The network file's SHA-256: what the estimates depend on beyond the spec (evaluation CSVs record
        it, and an evaluation is reused only for the same network, not merely the same path)."""
        self.device = torch.device(device)
        self.net = None
        self.manifest = None
        self._scenario = None
        self.reset(None)

    def _ensure(self, env) -> None:
        from .load import load_recognition

        if self.net is None or self._scenario != env.scenario.name:
            if sha256(self.path) != self.fingerprint:
                raise ConfigError(f"{self.path} changed since this evaluation began (a training writing it?): "
                                  "evaluate a finished or copied network, e.g. `sumo-svo keep` it first")
            self.net, self.manifest = load_recognition(self.path, str(self.device), env.features.static_table())
            if self.manifest.get("sha256") not in (None, self.fingerprint):  # replaced between the hash and the load
                raise ConfigError(f"{self.path} changed since this evaluation began (a training writing it?): "
                                  "evaluate a finished or copied network, e.g. `sumo-svo keep` it first")
            if self.manifest["scenario"] != env.scenario.name:
                raise ConfigError(f"{self.path} was trained on scenario {self.manifest['scenario']!r}, "
                                  f"not {env.scenario.name!r}")
            if self.manifest["observation"]["max_vehicles"] != env.cfg.observation.max_vehicles:
                raise ConfigError(f"{self.path} expects {self.manifest['observation']['max_vehicles']} vehicle slots, "
                                  f"this environment has {env.cfg.observation.max_vehicles}")
            trained = (self.manifest.get("vehicle") or {}).get("control", "pid")  # manifests before it: pid
            if trained != env.cfg.vehicle.control:
                raise ConfigError(f"{self.path} was trained on data of vehicles under control {trained!r}, this "
                                  f"environment's agents move under {env.cfg.vehicle.control!r} (vehicle.control)")
            self._scenario = env.scenario.name

    def reset(self, seed: int | None) -> None:
        self._seed = seed
        self._sum = self._count = None
        self.steps: list[tuple[int, float, int]] = []  # (step, mean |error|, pairs)

    @torch.no_grad()
    def estimate(self, env, rows: np.ndarray) -> np.ndarray:
        """(n, V) current-window estimates for the live agents `rows`."""
        self._ensure(env)
        self._refuse_seen_episode()
        obs = env.obs
        batch = observation_tensors(obs, self.device, rows, vehicles=recognition_view(obs["vehicles"][rows]))
        batch["own_svo"] = torch.as_tensor(env.svo[rows], device=self.device).float()
        return self.net(batch).cpu().numpy().astype(np.float32)

    def _refuse_seen_episode(self) -> None:
        if self._seed is not None:
            self._refuse(self.manifest, int(self._seed), 1)

    def _refuse(self, manifest: dict, first_seed: int, episodes: int) -> None:
        data = manifest.get("dataset") or {}
        if "seed" not in data or "episodes" not in data:
            return
        first, count = int(data["seed"]), int(data["episodes"])
        lo, hi = max(first, first_seed), min(first + count, first_seed + episodes)
        if lo < hi:
            what = f"episode seed {lo} is" if episodes == 1 else f"episode seeds {lo}..{hi - 1} (of {first_seed}.." \
                                                                  f"{first_seed + episodes - 1}) are"
            raise ConfigError(
                f"{what} among the {count} episodes (seeds {first}..{first + count - 1}) that {self.path}'s dataset "
                f"was collected from: its estimates there are not held out. Evaluate on other seeds (--seed, e.g. "
                f"100000, the suite's evaluation seeds)")

    def check_held_out(self, first_seed: int, episodes: int, scenario: str) -> None:
        """Before anything runs: refuse evaluation episodes first_seed .. first_seed + episodes - 1 on
        `scenario` that overlap the network's dataset (a dataset of another map shares no episode)."""
        from ..checkpoint import read_manifest

        manifest = read_manifest(self.path)
        if manifest.get("scenario") == Path(str(scenario)).name:
            self._refuse(manifest, int(first_seed), int(episodes))

    def fill(self, svo_in: np.ndarray, obs: dict[str, np.ndarray], rows: np.ndarray, env) -> None:
        if env is None or rows is None:
            raise ConfigError("the recog source needs the environment and the live rows (LearnedPolicy passes them)")
        slots = neighbour_slots(obs)
        est = self.estimate(env, rows)
        who = env.neighbour_index[rows]  # (n, V) agent index behind each slot, -1 for none / background
        if self.accumulate:
            if self._sum is None or self._sum.shape[0] != env.n or env.t == 0:
                self._sum = np.zeros((env.n, env.n))
                self._count = np.zeros((env.n, env.n))
            obs_i, slot_k = np.nonzero(slots)
            observer, target = rows[obs_i], who[obs_i, slot_k]
            self._sum[observer, target] += est[obs_i, slot_k]
            self._count[observer, target] += 1
            est = est.copy()
            est[obs_i, slot_k] = self._sum[observer, target] / self._count[observer, target]
        fill_known(svo_in, slots, est)
        if env.t == 0:
            self.steps = []  # a new episode, even for a caller that did not reset() the source
        if slots.any():
            err = recognition_errors(est, env.svo, who, slots)[slots]
            self.steps.append((int(env.t), float(err.mean()), int(slots.sum())))

    def episode_metrics(self) -> dict[str, float]:
        """The episode's recognition error: the mean over steps of the per-step mean error."""
        return {"recog_error": float(np.mean([e for _, e, _ in self.steps])) if self.steps else float("nan")}

    def step_rows(self) -> list[dict]:
        return [{"step": t, "recog_error": e, "pairs": n} for t, e, n in self.steps]


register_source("recog", lambda arg: RecognitionSource(arg), "recog:PATH")
register_source("recog-mean", lambda arg: RecognitionSource(arg, accumulate=True), "recog-mean:PATH")
