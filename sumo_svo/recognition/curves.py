"""Collect the recognition error against the number of agents and against the decision step (the
paper's Figs. 4-5): `sumo-svo recog-curves`.

The decision policy drives with true SVOs (deterministic actions) in the environment it was trained in
(`curves_env_config`); at every decision each recognition network estimates the SVO of every learned
agent in each agent's view, and its error is recorded: per step the mean |phi_hat - phi| over all valid
(observer, neighbour) pairs, per episode the mean of the per-step means (the paper's definition,
sumo_svo.metrics.recognition_errors). Every variant scores the same episodes (agent count n, episode k:
reset with seed SEED + k), so their curves are paired. One CSV row per (variant, agents, episode, step)
with a step that has at least one valid pair (sumo_svo.analysis.recognition.CURVE_COLUMNS); the table and
the two pictures come from sumo_svo.analysis.recognition (`sumo-svo table recog-curves`, `sumo-svo plot
recog-curves` read the CSV alone).

The CSV appears only complete. Rows go through the project's CsvLog (a metadata comment line, then the
header, every row flushed and fsynced, a row that fails half-way cut off again), which by itself leaves,
when the process is interrupted, a well-formed file of the episodes so far: the table would read it as a
finished collection with fewer episodes or agent counts. So the rows are written to `OUT.csv.partial`,
renamed to `OUT.csv` once every episode is in: an interrupted collection leaves `OUT.csv.partial` (rows of
whole episodes) and OUT.csv as it was before. The same collection run again (the same decision and
recognition checkpoints by SHA-256, scenario, environment config, seeds, agent counts and episodes, as the
partial file's metadata line records them) resumes it: the rows of the last episode in the file are dropped
(it may have been cut off between two rows) and the collection goes on from that episode. Each episode is
reset from its own seed, so a resumed CSV holds the rows an uninterrupted one does. Another collection under
the same name starts the partial file afresh. As a training resumes, a collection resumes across code
versions (the checkpoints and config are what is compared): its metadata line is the first run's.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..config import ConfigError, EnvConfig, TrainConfig, apply_overrides

RESUME_KEYS = ("checkpoint_sha256", "recog_sha256", "scenario", "seed", "agents", "episodes", "config")
"""The metadata a partial CSV must share with a collection for the collection to resume it (and a complete
one, for `reuse` to take it as this collection)."""
TRACE_KEYS = ("checkpoint_sha256", "recog_sha256", "scenario", "seed", "config")
"""The same for a traced episode (collect_episode_trace)."""
DEFAULT_AGENTS = [8, 10, 12, 14, 16, 18, 20]
DEFAULT_EPISODES = 200
DEFAULT_SEED = 20_000
"""Seeds 20,000+: other than the recognition dataset's (0+) and the test seeds."""
QUICK_AGENTS = [8, 20]
QUICK_EPISODES = 2

SPAWN_FIELDS = ("spawn", "spawn_length", "spawn_spacing")
"""The spawn layout and its density knobs, which go together (the same tuple as sumo_svo.cli.SPAWN_FIELDS;
a test keeps them equal)."""


def curve_plan(agents: list[int] | None, episodes: int | None, quick: bool = False) -> tuple[list[int], int]:
    """The agent counts and the episodes per count: those given, else --quick's ([8, 20], 2), else the
    defaults (8, 10, ..., 20; 200)."""
    agents = list(agents) if agents else list(QUICK_AGENTS if quick else DEFAULT_AGENTS)
    episodes = episodes if episodes is not None else (QUICK_EPISODES if quick else DEFAULT_EPISODES)
    _check_plan(agents, episodes)
    return agents, episodes


def _check_plan(agents: list[int], episodes: int) -> None:
    if episodes < 1:
        raise ConfigError(f"--episodes {episodes}: need at least 1")
    if not agents or any(n < 1 for n in agents) or len(set(agents)) != len(agents):
        raise ConfigError(f"--agents {' '.join(map(str, agents))}: give each agent count (>= 1) once")


def parse_variants(items: list[str]) -> dict[str, str]:
    """['full=PATH', 'wo-map=PATH', ...] -> {label: path}, each label once."""
    out: dict[str, str] = {}
    for item in items:
        label, sep, path = item.partition("=")
        label, path = label.strip(), path.strip()
        if not sep or not label or not path:
            raise ConfigError(f"--recog {item!r}: give LABEL=PATH, e.g. full=checkpoints/recog-merge-s0-full/best.pt")
        if label in out:
            raise ConfigError(f"--recog: label {label!r} given twice")
        out[label] = path
    if not out:
        raise ConfigError("--recog: give at least one LABEL=PATH")
    return out


def curves_env_config(checkpoint: str | Path, scenario: str | None = None, overrides: list[str] | tuple = (),
                      n_agents: int = 20) -> EnvConfig:
    """The environment of a collection: the decision checkpoint's own training environment (its scenario,
    spawn layout and density knobs, horizon, spawn speeds and jitter, background traffic, ...; a config
    saved before named layouts means the layout of that time), with
    - `scenario` when given (None = the trained one). On another map the trained layout does not carry
      over (layouts are a scenario's own): that map's default layout, unless `overrides` name one;
    - the SVOs of the figures: phi ~ U[0, 1] once per agent and episode (svo=random, svo_redraw off), as
      the recognition data are collected, whatever the policy was trained with;
    - `n_agents` (the largest count of the collection; run_episode sets each episode's), no GUI, no FCD;
    - then `overrides` (EnvConfig `--set` items, as `sumo-svo eval` takes them). Naming any of the spawn
      fields replaces the trained layout as a whole (the others at their defaults), as eval does.

    The command line fills `scenario` and the trained spawn fields with sumo_svo.cli.checkpoint_scenario
    first (refusing another map without --allow-other-scenario), as eval, voi and collect do."""
    from ..checkpoint import read_manifest

    saved = read_manifest(Path(checkpoint)).get("config")
    if not isinstance(saved, dict) or not isinstance(saved.get("env"), dict):
        raise ConfigError(f"{checkpoint}: its manifest holds no training config; pass a decision policy checkpoint "
                          "(`sumo-svo train` writes them)")
    env = TrainConfig.from_saved(saved).env
    given = {item.split("=", 1)[0].strip().removeprefix("env.") for item in overrides}
    if (scenario is not None and str(scenario) != str(env.scenario)) or given & set(SPAWN_FIELDS):
        default = EnvConfig()
        for key in SPAWN_FIELDS:
            setattr(env, key, getattr(default, key))
    if scenario is not None:
        env.scenario = str(scenario)
    env.n_agents, env.svo, env.svo_redraw, env.gui, env.fcd_output = n_agents, "random", False, False, None
    return apply_overrides(env, list(overrides)).validate()


def _check_recognition(recog: dict[str, str], scenario: str, decision_sha: str) -> dict[str, dict]:
    """Refuse a recognition checkpoint of another kind or map before anything runs; return what the
    metadata records of each: its path, SHA-256, and whether its dataset was collected from this policy."""
    from ..checkpoint import read_manifest

    out = {}
    for label, path in recog.items():
        m = read_manifest(Path(path))
        if m.get("kind") != "recognition":
            raise ConfigError(f"--recog {label}={path}: not a recognition checkpoint (kind {m.get('kind')!r}); "
                              "train one with `sumo-svo train-recog`")
        if m.get("scenario") != scenario:
            raise ConfigError(f"--recog {label}={path}: trained on scenario {m.get('scenario')!r}, this collection "
                              f"runs on {scenario!r}")
        out[label] = {"path": str(path), "sha256": m.get("sha256"),
                      "same_decision_policy": (m.get("decision") or {}).get("sha256") == decision_sha}
    return out


def _open_collection(cfg: EnvConfig, decision: str | Path, recog: dict[str, str], device: str, first_seed: int,
                     episodes: int):
    """(env, the decision policy, its manifest, the scenario name, what the metadata records of each network,
    {label: RecognitionSource}) of a collection, every network checked before anything is written: its kind,
    its map, and that none of the episodes first_seed .. first_seed + episodes - 1 is one of its dataset's."""
    from ..env import SVOEnv
    from ..learned import load_learned
    from .source import RecognitionSource

    env = SVOEnv(cfg)
    try:
        policy, _, manifest = load_learned(decision, env, device, deterministic=True)
        scenario = env.scenario.name
        recog_meta = _check_recognition(recog, scenario, manifest["sha256"])
        sources = {v: RecognitionSource(p, device=device) for v, p in recog.items()}
        for src in sources.values():
            src.check_held_out(first_seed, episodes, scenario)
    except BaseException:
        env.close()
        raise
    return env, policy, manifest, scenario, recog_meta, sources


def collect_curves(cfg: EnvConfig, decision: str | Path, recog: dict[str, str], agents: list[int], episodes: int,
                   seed: int, csv_path: str | Path, device: str = "cpu", progress: bool = True,
                   metadata: dict | None = None, reuse: bool = False, reuse_from: str | Path | None = None):
    """Run `episodes` episodes at each agent count of `agents` in the environment `cfg` (curves_env_config),
    the decision checkpoint driving, every recognition network of `recog` ({label: path}) scoring the same
    steps; write the rows to `csv_path` (atomically: see the module docstring) and return them as a
    DataFrame. The CSV's metadata line names the decision checkpoint and its SHA-256 (as verified on load),
    the recognition checkpoints and theirs, the environment config, the seeds and counts, and `metadata`.
    With `reuse`, a complete CSV at `csv_path` that holds this very collection (RESUME_KEYS of its metadata
    line), or else one of the same name in the folder `reuse_from` (copied to `csv_path` after that check), is
    read and returned, nothing run."""
    from tqdm import tqdm

    from ..analysis.recognition import CURVE_COLUMNS, read_curves
    from ..evaluate import run_episode
    from ..metrics import CsvLog, recognition_errors, run_metadata
    from ..svo_sources import neighbour_slots

    agents = list(agents)
    _check_plan(agents, episodes)
    recog = dict(recog)
    if not recog:
        raise ConfigError("--recog: give at least one LABEL=PATH")
    csv_path = Path(csv_path)
    partial = csv_path.with_name(csv_path.name + ".partial")
    env, policy, manifest, scenario, recog_meta, sources = _open_collection(cfg, decision, recog, device, seed, episodes)
    try:
        meta = run_metadata(decision=str(decision), checkpoint=str(decision), checkpoint_sha256=manifest["sha256"],
                            method=policy.name, recog=recog, recog_sha256={v: src.fingerprint for v, src in sources.items()},
                            recog_same_decision_policy={v: r["same_decision_policy"] for v, r in recog_meta.items()},
                            scenario=scenario, seed=seed, agents=agents, episodes=episodes, config=env.cfg.to_dict(),
                            **(metadata or {}))
        if reuse and _reused(csv_path, reuse_from, meta, RESUME_KEYS):
            return read_curves(csv_path)
        start = _resume_point(partial, meta, agents, episodes)
        bar = tqdm(total=len(agents) * episodes, initial=start, disable=not progress, desc=f"{scenario}/recog-curves",
                   unit="ep")
        with CsvLog(partial, CURVE_COLUMNS, meta, resume=start > 0) as log, bar:
            for index, (n, k) in enumerate((n, k) for n in agents for k in range(episodes)):
                if index < start:
                    continue
                rows_out: list[dict] = []

                def probe(e, result, n=n, k=k) -> None:
                    rows = np.flatnonzero(e.active)
                    if not len(rows):
                        return
                    obs = {key: e.obs[key][rows] for key in ("vehicle_type", "vehicles_mask")}
                    slots = neighbour_slots(obs)
                    if not slots.any():
                        return
                    who = e.neighbour_index[rows]
                    for variant, src in sources.items():
                        err = recognition_errors(src.estimate(e, rows), e.svo, who, slots)[slots]
                        rows_out.append({"scenario": scenario, "variant": variant, "n_agents": n, "episode": k,
                                         "seed": seed + k, "step": int(e.t), "error": float(err.mean()),
                                         "pairs": int(slots.sum())})

                for src in sources.values():
                    src.reset(seed + k)  # a network refuses the episodes of its own dataset
                run_episode(env, policy, seed + k, on_step=probe, n_agents=n)
                for r in rows_out:  # whole episodes only
                    log.write(r)
                bar.update()
    finally:
        env.close()
    os.replace(partial, csv_path)  # complete: only now under its name
    return read_curves(csv_path)


def _holds(csv_path: Path, meta: dict, keys: tuple[str, ...]) -> bool:
    """Whether the complete CSV at `csv_path` holds the collection `meta` describes (its `keys` equal)."""
    from ..metrics import read_metadata

    if not csv_path.is_file():
        return False
    old = read_metadata(csv_path)
    return bool(old) and all(_same(old.get(k), meta.get(k)) for k in keys)


def _reused(csv_path: Path, reuse_from: str | Path | None, meta: dict, keys: tuple[str, ...]) -> bool:
    """_holds for `csv_path`, else for the file of that name in `reuse_from` (or that name + .gz, as the
    larger curves CSVs are kept under docs/results), which is then copied to `csv_path` (atomically,
    decompressed)."""
    if _holds(csv_path, meta, keys):
        return True
    if reuse_from is None:
        return False
    kept = next((f for f in (Path(reuse_from) / csv_path.name, Path(reuse_from) / f"{csv_path.name}.gz")
                 if _holds(f, meta, keys)), None)
    if kept is None:
        return False
    import gzip

    from ..checkpoint import atomic_write_bytes

    data = kept.read_bytes()
    csv_path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(csv_path, gzip.decompress(data) if kept.suffix == ".gz" else data)
    return True


def _same(a, b) -> bool:
    """Equal as the metadata line stores them (JSON: tuples as lists, keys sorted)."""
    import json

    return json.dumps(a, sort_keys=True, default=str) == json.dumps(b, sort_keys=True, default=str)


def _resume_point(partial: Path, meta: dict, agents: list[int], episodes: int) -> int:
    """The index, in the collection's order (agent count, then episode), of the first episode to run: 0 for
    a fresh collection (no partial file, one of another collection, or one without rows), else the index of
    the last episode in `partial`, whose rows are dropped there first (it may be incomplete). The episodes
    before it are complete: rows are written episode after episode."""
    import sys

    from ..metrics import drop_partial_line, read_metadata, read_rows, truncate_rows

    if not partial.exists() or partial.stat().st_size == 0:
        return 0
    old = read_metadata(partial)
    differs = [k for k in RESUME_KEYS if not _same(old.get(k), meta.get(k))]
    if differs:
        print(f"[recog-curves] {partial}: another collection's rows (they differ in {', '.join(differs)}); starting afresh",
              file=sys.stderr)
        return 0
    drop_partial_line(partial)  # a row cut off in its write: not a row
    order = {n: i for i, n in enumerate(agents)}

    def index(row: dict) -> int:
        return order[int(row["n_agents"])] * episodes + int(row["episode"])

    try:
        done = [index(r) for r in read_rows(partial)]
    except (KeyError, ValueError, TypeError):  # a torn or foreign file: not resumable
        print(f"[recog-curves] {partial}: rows not readable as this collection's; starting afresh", file=sys.stderr)
        return 0
    if not done:
        return 0
    last = max(done)
    truncate_rows(partial, lambda r: index(r) < last)
    print(f"[recog-curves] {partial}: resuming at episode {last + 1} of {len(agents) * episodes} "
          "(the last episode in the file is collected again)", file=sys.stderr)
    return last


def collect_episode_trace(cfg: EnvConfig, decision: str | Path, variant: str, recog_path: str | Path, seed: int,
                          csv_path: str | Path, device: str = "cpu", metadata: dict | None = None,
                          reuse: bool = False, reuse_from: str | Path | None = None):
    """The paper's Fig. 5 as data: one episode (reset with `seed`, `cfg.n_agents` agents) of the decision
    checkpoint with the recognition network `recog_path` scoring every step; one row per (step, agent) alive
    at that step: its position, its true SVO and its own recognition error (the mean |phi_hat - phi| over
    the learned agents in its view, empty when it sees none; sumo_svo.analysis.recognition.TRACE_COLUMNS).
    Written atomically (to CSV.partial, renamed when the episode is over); returns it as a DataFrame.
    `sumo-svo plot recog-episode` draws it from the CSV alone. With `reuse`, a CSV at `csv_path` of this very
    episode (TRACE_KEYS of its metadata line), or else one of the same name in `reuse_from` (copied), is read
    and returned, nothing run."""
    from ..analysis.recognition import TRACE_COLUMNS, read_trace
    from ..evaluate import run_episode
    from ..metrics import CsvLog, recognition_errors, run_metadata
    from ..svo_sources import neighbour_slots

    csv_path = Path(csv_path)
    partial = csv_path.with_name(csv_path.name + ".partial")
    env, policy, manifest, scenario, recog_meta, sources = _open_collection(cfg, decision, {variant: str(recog_path)},
                                                                            device, seed, 1)
    try:
        src = sources[variant]
        src.reset(seed)
        meta = run_metadata(decision=str(decision), checkpoint=str(decision), checkpoint_sha256=manifest["sha256"],
                            method=policy.name, recog={variant: str(recog_path)},
                            recog_sha256={variant: sources[variant].fingerprint}, scenario=scenario, seed=seed,
                            config=env.cfg.to_dict(), decision_dt=env.cfg.decision_dt, **(metadata or {}))
        if reuse and _reused(csv_path, reuse_from, meta, TRACE_KEYS):
            return read_trace(csv_path)
        rows_out: list[dict] = []

        def probe(e, result) -> None:
            rows = np.flatnonzero(e.active)
            if not len(rows):
                return
            obs = {key: e.obs[key][rows] for key in ("vehicle_type", "vehicles_mask")}
            slots = neighbour_slots(obs)
            diff = recognition_errors(src.estimate(e, rows), e.svo, e.neighbour_index[rows], slots)
            pairs = slots.sum(1)
            with np.errstate(invalid="ignore"):
                err = np.where(pairs > 0, np.nansum(np.where(slots, diff, 0.0), 1) / np.maximum(pairs, 1), np.nan)
            xy = e.dynamics.poses[rows, :2]
            for j, i in enumerate(rows):
                rows_out.append({"scenario": scenario, "variant": variant, "seed": seed, "step": int(e.t),
                                 "agent": int(i), "x": float(xy[j, 0]), "y": float(xy[j, 1]), "svo": float(e.svo[i]),
                                 "error": "" if not np.isfinite(err[j]) else float(err[j]), "pairs": int(pairs[j])})

        run_episode(env, policy, seed, on_step=probe)
        with CsvLog(partial, TRACE_COLUMNS, meta) as log:
            for r in rows_out:
                log.write(r)
    finally:
        env.close()
    os.replace(partial, csv_path)
    return read_trace(csv_path)


def draw_episode_csv(csv_path: str | Path, out: str | Path) -> None:
    """Draw a traced episode CSV (collect_episode_trace) as the paper's Fig. 5: on the map of the scenario its
    metadata names, the agent with the longest error record followed."""
    from ..analysis.recognition import CHANCE_ERROR, read_trace, traced_agent
    from ..metrics import read_metadata
    from ..render import draw_recog_episode
    from ..scenario import load_scenario

    df = read_trace(csv_path)
    meta = read_metadata(csv_path)
    scenario = load_scenario((meta.get("config") or {}).get("scenario") or str(df["scenario"].iloc[0]))
    draw_recog_episode(df, scenario, traced_agent(df), out, float(meta.get("decision_dt", 0.25)), CHANCE_ERROR)
