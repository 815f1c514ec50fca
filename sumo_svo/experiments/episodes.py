"""Evaluation episodes of one checkpoint split over a pool (`sumo-svo eval --workers N`).

Episode k of an evaluation with seed S is reset with seed S + k whoever plays it, so the episodes are
cut into consecutive chunks, each chunk a pool task that plays its episodes with `evaluate.rollout` and
sends back its CSV text; the chunks are written in episode order as they arrive. The rows are those of
one worker (but for `wall_s`, the time each episode took). A worker keeps its environment and policy
between chunks of the same evaluation (one SUMO per process).
"""
from __future__ import annotations

import csv
import io
import json
import math
import os
import tempfile
from pathlib import Path

from ..pool import Pool, Task
from .grid import NETWORK_SOURCES

_CACHE: dict = {}  # this worker's environment and policy: {"key": ..., "env": ..., "policy": ...}


def chunks(episodes: int, workers: int) -> list[tuple[int, int]]:
    """(first episode, count) of consecutive chunks: about four per worker (a slow chunk does not hold up
    the end), at most 10 episodes each (rows come back as they are played)."""
    size = max(1, min(10, math.ceil(episodes / (4 * workers))))
    return [(k, min(size, episodes - k)) for k in range(0, episodes, size)]


def _policy(env_cfg: dict, checkpoint: str, neighbour_svo: str | None, device: str, threads: int,
            network_sha: str | None = None):
    """This worker's environment and deterministic policy for the evaluation, built once per worker (again
    when the network file of its source is another: `network_sha`)."""
    key = json.dumps([env_cfg, checkpoint, neighbour_svo, device, network_sha], sort_keys=True)
    if _CACHE.get("key") == key:
        return _CACHE["env"], _CACHE["policy"]
    if "env" in _CACHE:
        _CACHE.pop("env").close()
        _CACHE.clear()
    import torch

    from ..config import EnvConfig
    from ..env import SVOEnv
    from ..evaluate import checkpoint_policy
    from ..recognition import source as _recog  # noqa: F401 (registers recog:PATH and recog-mean:PATH)
    from ..svo_sources import parse_source

    if threads:
        torch.set_num_threads(threads)
    env = SVOEnv(EnvConfig.from_dict(env_cfg))
    try:
        policy, _ = checkpoint_policy(env, checkpoint, parse_source(neighbour_svo) if neighbour_svo else None, device)
    except BaseException:
        env.close()
        raise
    _CACHE.update(key=key, env=env, policy=policy, method=policy.name)
    return env, policy


def eval_chunk(env_cfg: dict, checkpoint: str, neighbour_svo: str | None, device: str, threads: int, seed: int,
               first: int, count: int, files: tuple[bool, bool, bool], metadata: dict) -> dict[str, str]:
    """Pool task: episodes first .. first + count - 1; returns the text of the per-episode CSV and, where
    `files` asks for them (episodes, agents, steps), of the per-agent and per-step CSVs."""
    from ..evaluate import rollout

    expected = metadata.get("neighbour_svo_sha256")
    env, policy = _policy(env_cfg, checkpoint, neighbour_svo, device, threads, expected)
    got = getattr(getattr(policy, "source", None), "fingerprint", None)
    if expected and got != expected:  # every chunk scores the network the evaluation began with
        from ..errors import ConfigError

        raise ConfigError(f"{neighbour_svo}: the network file changed since this evaluation began (SHA-256 "
                          f"{expected[:12]} -> {str(got)[:12]}; a training writing it?): evaluate a finished or "
                          "copied network, e.g. `sumo-svo keep` it first")
    with tempfile.TemporaryDirectory(prefix="sumo-svo-eval-") as tmp:
        paths = {name: os.path.join(tmp, f"{name}.csv") if want else None
                 for name, want in zip(("episodes", "agents", "steps"), files)}
        rollout(env, policy, _CACHE["method"], count, seed, paths["episodes"], paths["agents"], progress=False,
                metadata=metadata, steps_csv_path=paths["steps"], first_episode=first)
        return {name: Path(p).read_text(encoding="utf-8") for name, p in paths.items() if p}


def _without_header(text: str) -> str:
    """The rows of a CSV text: its metadata comment and header dropped."""
    lines = [ln for ln in text.splitlines(keepends=True) if not ln.startswith("#")]
    return "".join(lines[1:])


def _rows(text: str) -> list[dict]:
    body = "".join(ln for ln in text.splitlines(keepends=True) if not ln.startswith("#"))
    return [{k: _number(v) for k, v in r.items()} for r in csv.DictReader(io.StringIO(body))]


def parallel_eval(pool: Pool, env_cfg: dict, checkpoint: str, neighbour_svo: str | None, episodes: int, seed: int,
                  csv_path: str | None, agents_csv_path: str | None = None, steps_csv_path: str | None = None,
                  device: str = "cpu", threads: int = 1, metadata: dict | None = None) -> list[dict]:
    """Play `episodes` episodes on `pool`; write the CSVs in episode order (each chunk as soon as those
    before it are written) and return the per-episode rows (numbers as float)."""
    want = (True, bool(agents_csv_path), bool(steps_csv_path))
    metadata = dict(metadata or {})
    prefix, _, path = (neighbour_svo or "").partition(":")
    if prefix in NETWORK_SOURCES and Path(path).is_file():  # what every chunk must score, and the CSVs record
        from ..checkpoint import sha256

        metadata["neighbour_svo_sha256"] = sha256(Path(path))
    tasks = [Task(f"episodes {a}-{a + n - 1}", eval_chunk,
                  (env_cfg, str(checkpoint), neighbour_svo, device, threads, seed, a, n, want, metadata), fresh=False)
             for a, n in chunks(episodes, pool.workers)]
    handles = {}
    for name, path in (("episodes", csv_path), ("agents", agents_csv_path), ("steps", steps_csv_path)):
        if path:
            Path(path).parent.mkdir(parents=True, exist_ok=True)
            handles[name] = open(path, "w", encoding="utf-8", newline="")
    arrived: dict[int, dict[str, str]] = {}
    written, failed, rows = 0, [], []
    try:
        for outcome in pool.run(tasks):
            if not outcome.ok:
                last = outcome.error.strip().splitlines()[-1] if outcome.error.strip() else ""
                failed.append(f"{outcome.task.name}: {outcome.status} after {outcome.attempts} tries ({last})")
                continue
            arrived[tasks.index(outcome.task)] = outcome.value
            while written in arrived:  # in episode order, the header once
                texts = arrived.pop(written)
                rows += _rows(texts["episodes"])
                for name, fh in handles.items():
                    fh.write(texts[name] if written == 0 else _without_header(texts[name]))
                    fh.flush()
                    os.fsync(fh.fileno())
                written += 1
    finally:
        for fh in handles.values():
            fh.close()
    if failed:
        raise EvaluationFailed("evaluation chunks failed: " + "; ".join(failed)
                               + (f"; {csv_path} holds the {len(rows)} episodes before the first of them" if csv_path else ""))
    return rows


class EvaluationFailed(RuntimeError):
    """Some chunks of a parallel evaluation failed twice."""


def _number(text: str):
    try:
        return float(text)
    except ValueError:
        return text
