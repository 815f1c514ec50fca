"""Collect the recognition dataset: rollouts of a decision policy with true SVOs.

The decision policy drives with its own and its neighbours' true SVOs, phi ~ U[0, 1] i.i.d. per agent
and episode, 8-20 agents per episode as in training. Actions are deterministic by default (tanh of the
Gaussian mean), because that is how the policy drives when Recog is evaluated: the recognition network
then learns on the behaviour it will face (`stochastic=True` samples actions instead, seeded per
episode). Every live agent at every decision is one sample (dataset.py).

Episodes come in fixed chunks (chunk c = episodes c*E .. c*E + E - 1, episode k reset with seed
`seed + k`); each chunk becomes one shard, written by whichever worker process ran it. The dataset is
the first chunks in order until `samples` is reached, the last one cut to the exact count, so the data
are identical for any number of workers. An interrupted collection resumes: finished chunks (shard +
its `.json`) are kept; a complete one asked for again (the same settings and count) is returned as it is.
"""
from __future__ import annotations

import hashlib
import json
import sys
import time
from pathlib import Path

import numpy as np

from ..config import ConfigError, EnvConfig
from .dataset import FIELDS, FORMAT_VERSION, DatasetError, bytes_per_sample, file_sha256, read_shard, write_manifest, write_shard

_WORKER: dict = {}


def _setup(env_cfg: dict, checkpoint: str, stochastic: bool, threads: int) -> None:
    """Per process: one environment (libsumo holds one simulation per process) and the decision policy.
    An error is kept and raised by the first chunk (a failing pool initializer would respawn forever)."""
    try:
        import torch

        from ..env import SVOEnv
        from ..learned import load_learned

        torch.set_num_threads(max(threads, 1))
        env = SVOEnv(EnvConfig.from_dict(env_cfg))
        policy, _, _ = load_learned(checkpoint, env, "cpu", deterministic=not stochastic)
        _WORKER.update(env=env, policy=policy)
    except Exception as exc:  # noqa: BLE001 - re-raised in _run_chunk, in the parent's view
        _WORKER["error"] = exc


def episode_samples(env, policy, seed: int, episode: int) -> dict[str, np.ndarray]:
    """Play one episode; every live agent at every decision is one sample."""
    import torch

    from ..features import AGENT, SVO_COLUMN, recognition_view
    from ..tensors import MODEL_KEYS

    torch.manual_seed(seed)  # only sampled actions draw from it
    parts: list[dict[str, np.ndarray]] = []

    def keep(e, result) -> None:
        rows = np.flatnonzero(e.active)
        if not len(rows):
            return
        o = {k: e.obs[k][rows] for k in MODEL_KEYS}
        present = o["vehicles_mask"].any(-1)
        mask = (o["vehicle_type"] == AGENT) & present
        parts.append({
            "vehicles": recognition_view(o["vehicles"]), "vehicles_mask": o["vehicles_mask"],
            "vehicle_type": o["vehicle_type"], "static_id": o["static_id"], "static_pose": o["static_pose"],
            "own_svo": e.svo[rows], "target_svo": np.where(mask, o["vehicles"][..., SVO_COLUMN].max(-1), 0.0),
            "target_mask": mask, "episode": np.full(len(rows), episode), "seed": np.full(len(rows), seed),
            "step": np.full(len(rows), e.t),
        })

    from ..evaluate import run_episode

    run_episode(env, policy, seed, on_step=keep)
    return {k: np.concatenate([p[k] for p in parts]).astype(dt) for k, dt in FIELDS.items()}


def _run_chunk(job: tuple[int, int, int, str]) -> dict:
    chunk, per_chunk, seed, folder = job
    if "error" in _WORKER:
        raise _WORKER["error"]
    env, policy = _WORKER["env"], _WORKER["policy"]
    parts = [episode_samples(env, policy, seed + k, k) for k in range(chunk * per_chunk, (chunk + 1) * per_chunk)]
    arrays = {k: np.concatenate([p[k] for p in parts]) for k in FIELDS}
    path = Path(folder) / f"shard-{chunk:05d}.npz"
    digest = write_shard(path, arrays)
    info = {"chunk": chunk, "file": path.name, "samples": int(len(arrays["own_svo"])), "sha256": digest,
            "episodes": [chunk * per_chunk, (chunk + 1) * per_chunk]}
    from ..checkpoint import atomic_write_bytes

    atomic_write_bytes(path.with_suffix(".json"), json.dumps(info).encode())
    return info


def _pool_chunk(setup: tuple[dict, str, bool, int], job: tuple[int, int, int, str]) -> dict:
    """Pool task: one chunk, in a worker that keeps its environment and policy for the next chunks."""
    if _WORKER.get("setup") != setup:
        if "env" in _WORKER:
            _WORKER["env"].close()
        _WORKER.clear()
        _setup(*setup)
        _WORKER["setup"] = setup
    return _run_chunk(job)


def _complete(folder: Path, samples: int, settings: dict) -> dict | None:
    """The manifest of a complete collection of exactly `samples` with these `settings` in `folder`, every
    shard there with its .json as the manifest records it and its SHA-256 as recorded (a shard replaced by an
    interrupted re-collection is run again instead); else None."""
    try:
        manifest = json.loads((folder / "manifest.json").read_text())
        if not manifest.get("complete") or manifest.get("samples") != samples:
            return None
        if any(manifest.get(k) != v for k, v in json.loads(json.dumps(settings)).items()):  # as JSON keeps them
            return None
        for shard in manifest.get("shards", []):
            path = folder / shard["file"]
            if json.loads(path.with_suffix(".json").read_text()) != shard or file_sha256(path) != shard["sha256"]:
                return None
    except (OSError, ValueError, KeyError, TypeError):
        return None
    return manifest


def _finished_chunk(folder: Path, chunk: int) -> dict | None:
    meta = folder / f"shard-{chunk:05d}.json"
    if not meta.exists():
        return None
    info = json.loads(meta.read_text())
    if info.get("cut"):  # cut to an earlier --samples: its episodes' tail is missing, so run it again
        return None
    shard = folder / info["file"]
    if not shard.exists() or file_sha256(shard) != info["sha256"]:
        return None
    return info


def collect(checkpoint: str | Path, scenario: str, samples: int, out: str | Path, seed: int = 0, workers: int = 1,
            episodes_per_shard: int = 10, stochastic: bool = False, env_overrides: list[str] | None = None,
            progress: bool = True, ray_address: str | None = None) -> dict:
    """Collect `samples` samples into `out`; returns the manifest. More than one worker, or a
    `ray_address`, runs the chunks on the shared pool (sumo_svo.pool: local processes or Ray)."""
    from ..checkpoint import read_manifest as read_ckpt_manifest, versions
    from ..config import TrainConfig, apply_overrides

    if samples < 1:
        raise ConfigError(f"--samples {samples}: need at least 1")
    if workers < 1:
        raise ConfigError(f"--workers {workers}: need at least 1")
    if episodes_per_shard < 1:
        raise ConfigError(f"--episodes-per-shard {episodes_per_shard}: need at least 1")
    checkpoint = Path(checkpoint)
    ckpt_manifest = read_ckpt_manifest(checkpoint)
    train_cfg = TrainConfig.from_saved(ckpt_manifest["config"])
    env_cfg = train_cfg.env
    env_cfg.scenario, env_cfg.n_agents, env_cfg.svo, env_cfg.gui = scenario, None, "random", False
    env_cfg = apply_overrides(env_cfg, env_overrides or []).validate()
    if env_cfg.observation != train_cfg.env.observation:
        raise ConfigError(f"{checkpoint} was trained with other observation sizes than the collection would use "
                          "(--set observation.*): collect with the policy's own")
    decision_sha = file_sha256(checkpoint)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    settings = {"format_version": FORMAT_VERSION, "scenario": env_cfg.scenario,
                "decision": {"path": str(checkpoint), "sha256": decision_sha, "method": train_cfg.method},
                "seed": seed, "episodes_per_shard": episodes_per_shard, "actions": "sampled" if stochastic else "deterministic",
                "env": env_cfg.to_dict(), "fields": {k: np.dtype(v).name for k, v in FIELDS.items()}}
    key = hashlib.sha256(json.dumps(settings, sort_keys=True).encode()).hexdigest()[:16]
    settings_path = out / "settings.json"
    if settings_path.exists():
        saved = json.loads(settings_path.read_text())
        if saved.get("key") != key:
            raise DatasetError(f"{out} holds a collection with other settings (scenario, decision checkpoint, seed, "
                               "shard size or environment); use another --out or delete the folder")
    else:
        from ..checkpoint import atomic_write_bytes

        atomic_write_bytes(settings_path, json.dumps({"key": key, **settings}, indent=1, sort_keys=True).encode())
    finished = _complete(out, samples, settings)
    if finished is not None:  # this very collection, already done: nothing to run again or rewrite
        print(f"[sumo-svo] {out} already holds these {samples} samples (complete)", file=sys.stderr)
        return finished

    from tqdm import tqdm

    bar = tqdm(total=samples, disable=not progress, unit="sample", dynamic_ncols=True, desc=f"collect {env_cfg.scenario}")
    t0 = time.perf_counter()
    done: list[dict] = []
    total = 0

    def accept(info: dict) -> bool:
        nonlocal total
        done.append(info)
        total += info["samples"]
        bar.update(min(info["samples"], samples - bar.n))
        return total >= samples

    chunk = 0
    while True:  # finished chunks of an earlier, interrupted collection
        info = _finished_chunk(out, chunk)
        if info is None:
            break
        chunk += 1
        if accept(info):
            break
    resumed = chunk
    if total < samples:
        def job(c: int) -> tuple[int, int, int, str]:
            return c, episodes_per_shard, seed, str(out)

        if workers == 1 and not ray_address:
            _setup(env_cfg.to_dict(), str(checkpoint), stochastic, 1)
            try:
                c = resumed
                while not accept(_run_chunk(job(c))):
                    c += 1
            finally:
                _WORKER.pop("env").close()
        else:
            import itertools

            from ..pool import Task, make_pool

            setup = (env_cfg.to_dict(), str(checkpoint), stochastic, 1)
            tasks = (Task(f"chunk {c}", _pool_chunk, (setup, job(c)), fresh=False) for c in itertools.count(resumed))
            finished: dict[int, dict] = {}
            c, enough = resumed, False
            with make_pool(workers, ray_address) as pool:
                for outcome in pool.run(tasks):  # endless: stopped once enough samples are in
                    if not outcome.ok:
                        raise DatasetError(f"collect {outcome.task.name} {outcome.status} after {outcome.attempts} tries; "
                                           f"the finished chunks are kept, rerun to resume:\n{outcome.error}")
                    finished[outcome.value["chunk"]] = outcome.value
                    while c in finished and not enough:  # accepted in chunk order, whatever finishes first
                        enough = accept(finished.pop(c))
                        c += 1
                    if enough:
                        break
        for tmp in out.glob("*.tmp"):  # shards of chunks stopped in flight
            tmp.unlink(missing_ok=True)
    bar.close()
    elapsed = time.perf_counter() - t0
    # Cut the last chunk to the exact count (its shard is rewritten; its .json says so).
    last = done[-1]
    excess = total - samples
    if excess > 0:
        path = out / last["file"]
        arrays = read_shard(path, last["sha256"])
        keep = last["samples"] - excess
        arrays = {k: v[:keep] for k, v in arrays.items()}
        last.update(samples=keep, sha256=write_shard(path, arrays), cut=True)
        from ..checkpoint import atomic_write_bytes

        atomic_write_bytes(path.with_suffix(".json"), json.dumps(last).encode())
    for stale in sorted(out.glob("shard-*.npz")):  # chunks run past the count by other workers
        if stale.name not in {d["file"] for d in done}:
            stale.unlink()
            stale.with_suffix(".json").unlink(missing_ok=True)
    first = read_shard(out / done[0]["file"])
    bps = bytes_per_sample(first)
    manifest = {**settings, "complete": True, "samples": samples, "shards": done, "bytes_per_sample": bps,
                "episodes": int(sum(d["episodes"][1] - d["episodes"][0] for d in done)),
                "targets": None, "collect_seconds": round(elapsed, 1), "workers": workers, "resumed_chunks": resumed,
                "versions": versions()}
    manifest["targets"] = int(sum(read_shard(out / d["file"])["target_mask"].sum() for d in done))
    write_manifest(out, manifest)
    rate = (samples - sum(d["samples"] for d in done[:resumed])) / max(elapsed, 1e-9)
    print(f"[sumo-svo] {samples} samples ({manifest['targets']} targets) in {len(done)} shards, {bps} bytes per sample, "
          f"{rate:.0f} samples/s with {workers} worker(s) -> {out}", file=sys.stderr)
    return manifest
