"""Rollouts of any policy over the batched core, with per-episode (and per-agent) metric rows.

A policy is anything with `__call__(env) -> (N, 2) actions` (and optionally `reset(seed)`);
episode k of a run with seed S is reset with seed S + k, so each row can be replayed on its own.
"""
from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np

from .conflicts import PassTracker, scenario_conflicts
from .env import SVOEnv
from .config import ConfigError
from .metrics import AGENT_COLUMNS, EPISODE_COLUMNS, STEP_COLUMNS, CsvLog, run_metadata
from .svo_sources import LCFInput

RATE_KEYS = ("success", "arrived", "crash", "collision", "offroad", "offroute", "wrong_lane", "removed_by_sumo")


@dataclass
class EpisodeResult:
    seed: int
    summary: dict  # rates in [0, 1], speed in [0, 1], steps, n_agents
    agents: dict  # (N,) arrays from SVOEnv.agent_results()
    wall_s: float


def run_episode(env: SVOEnv, policy: Callable, seed: int, on_step: Callable | None = None, n_agents: int | None = None) -> EpisodeResult:
    """Play one episode from `reset(seed)` to its end; `on_step(env, result)` sees the state after the
    reset (result None) and after every step."""
    start = time.perf_counter()
    env.reset(seed=seed, n_agents=n_agents)
    if hasattr(policy, "reset"):
        policy.reset(seed)
    if on_step is not None:
        on_step(env, None)
    while not env.done:
        result = env.step(policy(env))
        if on_step is not None:
            on_step(env, result)
    return EpisodeResult(seed, env.episode_summary(), env.agent_results(), time.perf_counter() - start)


def record_episode(env: SVOEnv, policy: Callable, seed: int) -> dict:
    """Play an episode and keep every frame, for `render.write_episode`: poses (T+1, N, 4), active
    (T+1, N) (on the road in that frame), background poses per frame, arrived and crashed (T+1,) (agents
    so far), the episode's summary and svo (N,)."""
    frames: dict[str, list] = {"poses": [], "active": [], "background": [], "arrived": [], "crashed": []}

    def keep(e: SVOEnv, result) -> None:
        frames["poses"].append(e.dynamics.poses.copy())
        # Still active, or stopped by the horizon (not by an event): on the road in this frame.
        frames["active"].append(e.active | (result.truncated if result is not None else False))
        frames["background"].append(e.background_poses.copy())
        so_far = e.agent_results()
        frames["arrived"].append(int(so_far["arrived"].sum()))
        frames["crashed"].append(int(so_far["crash"].sum()))

    result = run_episode(env, policy, seed, on_step=keep)
    return {"poses": np.stack(frames["poses"]), "active": np.stack(frames["active"]), "background": frames["background"],
            "arrived": frames["arrived"], "crashed": frames["crashed"], "summary": result.summary, "svo": env.svo.copy()}


def episode_row(k: int, res: EpisodeResult, scenario: str, policy: str, svo_setting: str, neighbour_svo: str = "n/a") -> dict:
    row = {"episode": k, "scenario": scenario, "policy": policy, "seed": res.seed, "n_agents": res.summary["n_agents"],
           "svo_setting": svo_setting, "neighbour_svo": neighbour_svo}
    row.update({key: 100.0 * res.summary[key] for key in RATE_KEYS})
    row.update({"speed": 100.0 * res.summary["speed"], "steps": res.summary["steps"], "wall_s": res.wall_s,
                "recog_error": res.summary.get("recog_error", float("nan"))})
    return row


def agent_rows(k: int, res: EpisodeResult, env: SVOEnv, passes: PassTracker | None = None) -> Iterator[dict]:
    a = res.agents
    names, steps = passes.per_agent(env.route_index) if passes is not None else ([""] * env.n, np.full(env.n, -1))
    for i, vid in enumerate(env.agent_ids):
        row = {"episode": k, "seed": res.seed, "agent": vid, "svo": float(env.svo[i]),
               "route": env.scenario.routes[env.route_index[i]].id, "success": int(a["success"][i]),
               "arrived": int(a["arrived"][i]), "speed": float(a["speed"][i]), "steps": int(a["steps"][i])}
        row.update({f"{k2}_step": int(a[f"{k2}_step"][i]) for k2 in ("collision", "offroad", "offroute", "wrong_lane", "arrived", "removed_by_sumo")})
        row.update(conflict=names[i], conflict_step=int(steps[i]))
        yield row


def source_spec(policy) -> str:
    """The neighbour-SVO source a policy reads ("n/a" for policies that read no SVO inputs)."""
    return getattr(getattr(policy, "source", None), "spec", "n/a")


def rollout(
    env: SVOEnv,
    policy: Callable,
    policy_name: str,
    episodes: int,
    seed: int,
    csv_path: str | None = None,
    agents_csv_path: str | None = None,
    progress: bool = True,
    metadata: dict | None = None,
    steps_csv_path: str | None = None,
    first_episode: int = 0,
) -> list[dict]:
    """Run `episodes` episodes; write one CSV row per episode (and per agent, and per step of a recognition
    source) as each ends. Returns the rows. `first_episode` > 0 runs episodes first_episode, ... of the
    run with seed `seed` (episode k is reset with seed + k): a part of it, as a pool worker runs."""
    from tqdm import tqdm

    nsvo = source_spec(policy)
    source = getattr(policy, "source", None)
    fingerprint = getattr(source, "fingerprint", None)  # a network source: the file's SHA-256 (voi's reuse rule)
    extra = {**({"neighbour_svo_sha256": fingerprint} if fingerprint else {}), **(metadata or {})}
    meta = run_metadata(config=env.cfg.to_dict(), seed=seed, policy=policy_name, neighbour_svo=nsvo, **extra)
    if steps_csv_path and not hasattr(source, "step_rows"):
        raise ConfigError(f"--steps-csv: the neighbour SVO source {source_spec(policy)!r} estimates nothing; "
                          "per-step recognition errors need recog:PATH")
    ep_log = CsvLog(csv_path, EPISODE_COLUMNS, meta) if csv_path else None
    ag_log = CsvLog(agents_csv_path, AGENT_COLUMNS, meta) if agents_csv_path else None
    st_log = CsvLog(steps_csv_path, STEP_COLUMNS, meta) if steps_csv_path else None
    rows = []
    passes = PassTracker(scenario_conflicts(env.scenario)) if ag_log else None
    bar = tqdm(range(first_episode, first_episode + episodes), disable=not progress, desc=f"{env.scenario.name}/{policy_name}", unit="ep")
    try:
        for k in bar:
            res = run_episode(env, policy, seed + k, on_step=passes)
            if hasattr(source, "episode_metrics"):
                res.summary.update(source.episode_metrics())
            row = episode_row(k, res, env.scenario.name, policy_name, env.cfg.svo, nsvo)
            rows.append(row)
            if ep_log:
                ep_log.write(row)
            if ag_log:
                for r in agent_rows(k, res, env, passes):
                    ag_log.write(r)
            if st_log:
                for r in source.step_rows():
                    st_log.write({"episode": k, "seed": res.seed, "n_agents": env.n, **r})
            bar.set_postfix(success=f"{np.mean([r['success'] for r in rows]):.1f}%", crash=f"{np.mean([r['crash'] for r in rows]):.1f}%")
    finally:
        for log in (ep_log, ag_log, st_log):
            if log:
                log.close()
    return rows


def summarise(rows: list[dict], keys: tuple[str, ...] = ("success", "crash", "speed")) -> dict[str, tuple[float, float]]:
    """Mean and standard deviation over episodes of each metric (percent)."""
    return {k: (float(np.mean([r[k] for r in rows])), float(np.std([r[k] for r in rows]))) for k in keys}


@dataclass
class CheckpointRun:
    """Where one evaluation of a checkpoint writes (None = not written)."""

    source: object | None = None  # an SVOSource for the neighbour slots; None = the method's training source
    csv: str | None = None
    agents_csv: str | None = None
    steps_csv: str | None = None
    shared_ego: float | None = None  # for a policy with an ego input (CoPO's LCF): every agent's value, fixed


def evaluate_checkpoint(env: SVOEnv, checkpoint: str, runs: list[CheckpointRun], episodes: int, seed: int,
                        device: str = "cpu", progress: bool = True, metadata: dict | None = None,
                        first_episode: int = 0) -> list[list[dict]]:
    """The one evaluation sequence of a trained policy (eval, voi and the pool's chunks): load the actor
    once, then for each run its deterministic rollout on the same seeds, CSVs written as episodes end
    (their metadata: the checkpoint, its SHA-256 as verified on load, and `metadata`). Returns each
    run's rows."""
    out = []
    loaded, meta = checkpoint_policy(env, checkpoint, device=device)
    for run in runs:
        policy = loaded.with_source(run.source)
        if run.shared_ego is not None and policy.ego is not None:
            policy = policy.with_ego(LCFInput(run.shared_ego, 0.0))
        ego = {"ego_input": policy.ego.spec} if policy.ego is not None else {}  # CoPO's LCF distribution, as used
        out.append(rollout(env, policy, policy.name, episodes, seed, run.csv, run.agents_csv, progress=progress,
                           metadata=meta | ego | (metadata or {}), steps_csv_path=run.steps_csv, first_episode=first_episode))
    return out


def checkpoint_policy(env: SVOEnv, checkpoint: str, source=None, device: str = "cpu"):
    """(the deterministic LearnedPolicy of a checkpoint for `env`, the metadata its CSVs record: the
    checkpoint and its SHA-256 as verified on load). The first step of every evaluation of a checkpoint."""
    from .learned import load_learned

    policy, _, manifest = load_learned(checkpoint, env, device, deterministic=True, source=source)
    return policy, {"checkpoint": str(checkpoint), "checkpoint_sha256": manifest["sha256"]}
