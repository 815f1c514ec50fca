"""Value of SVO information: does the decision policy use what it is told about its neighbours?

A paired evaluation of one checkpoint under several neighbour-SVO sources (the same episode seeds for
every source): success, crash and speed, each source's difference from the reference (the first
source, normally `true`) with a paired bootstrap 95 % interval over episodes. Then, for every source,
how behaviour follows the agent's own SVO: success, speed and arrival per SVO bin, the speed gap
between the highest and the lowest bin, and the yielding order at the scenario's conflict points (of
two agents from different routes that pass the same point within `window` seconds, how often the
lower-SVO one passes first; 50 % = no order).

Outputs in `out/`: `eval-<source>.csv`, `agents-<source>.csv` (the usual per-episode and per-agent
CSVs), `voi.md` (the tables) and `voi.json` (the same numbers).
"""
from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

from .config import ConfigError, EnvConfig
from .stats import bootstrap_mean, paired_difference, ratio_bootstrap

METRICS = ("success", "crash", "speed")
SVO_BINS = 5


def slug(source: str) -> str:
    """A file-name-safe form of a source spec ('constant:0.5' -> 'constant-0.5', 'recog:runs/x/best.pt' ->
    'recog-x', 'recog-mean:a/net.pt' -> 'recog-mean-net')."""
    prefix, _, arg = source.partition(":")
    if prefix.startswith("recog"):
        path = Path(arg)
        arg = path.parent.name if path.stem in ("best", "final", "latest") and path.parent.name else path.stem
    return re.sub(r"[^A-Za-z0-9._-]+", "-", f"{prefix}-{arg}" if arg else prefix)


def already_evaluated(out: Path, spec: str, checkpoint: str, episodes: int, seed: int, cfg: EnvConfig, sha: str,
          neighbour_svo: str | None = "", source_sha: str | None = None, agents: bool = True) -> bool:
    """The CSVs of `spec` in `out` already hold this evaluation (same checkpoint, environment config,
    seeds and count, and a complete agents CSV unless `agents` is False: Fig. 3's tables read the episode
    CSV alone); `neighbour_svo` is the source they must name ("" = `spec`
    itself, None = the method's own, whichever it is, never a network's); `source_sha`, for a source that runs a network file
    (recog:PATH), the SHA-256 the CSVs must record for it: such a source is matched by its kind and that
    SHA-256, not its path (a network retrained at the same path is not the evaluated one, a copy kept
    elsewhere is; CSVs written before the SHA was recorded are evaluated again)."""
    from .metrics import read_metadata, read_rows

    ep, ag = out / f"eval-{slug(spec)}.csv", out / f"agents-{slug(spec)}.csv"
    if not (ep.exists() and (ag.exists() or not agents)):
        return False
    meta, rows = read_metadata(ep), read_rows(ep)
    same = meta.get("checkpoint_sha256") == sha if "checkpoint_sha256" in meta else meta.get("checkpoint") == str(checkpoint)
    agent_episodes = {int(r["episode"]) for r in read_rows(ag)} if ag.exists() else None
    config = json.loads(json.dumps(cfg.to_dict()))  # as the metadata holds it (tuples become lists)
    saved = meta.get("config")
    if isinstance(saved, dict):  # written before fields added since (spawn): read with their meaning then
        saved = json.loads(json.dumps(EnvConfig.from_saved(saved).validate().to_dict()))
    named = neighbour_svo or spec
    if source_sha is None:
        # None: the method's own source, whichever it is, but never a network file (no method trains on one)
        source_ok = (not meta.get("neighbour_svo_sha256") if neighbour_svo is None
                     else meta.get("neighbour_svo") == named)
    else:  # a network source is its kind (recog, recog-mean) and its file, wherever that lies: an evaluation
        # made before `sumo-svo keep` moved the network from runs/ to checkpoints/ holds for the kept copy
        kind = str(meta.get("neighbour_svo") or "").partition(":")[0]
        source_ok = ((neighbour_svo is None or kind == named.partition(":")[0])
                     and meta.get("neighbour_svo_sha256") == source_sha)
    return (same and source_ok and saved == config
            and [int(r["seed"]) for r in rows] == list(range(seed, seed + episodes))
            and (agent_episodes == set(range(episodes)) if agents else agent_episodes in (None, set(range(episodes)))))


def reused(out: Path, reuse_from: Path | None, spec: str, checkpoint: str, episodes: int, seed: int, cfg: EnvConfig,
           sha: str, neighbour_svo: str | None = "", source_sha: str | None = None, agents: bool = True) -> bool:
    """Whether this evaluation of `spec` need not run: its CSVs in `out` already hold it (already_evaluated),
    or those of the same names in `reuse_from` (committed evaluations, e.g. docs/results/stage1/<run>/voi) do,
    and are then copied into `out` (each atomically; files of `out` that do not hold it are replaced, and an
    agents CSV of `out` with no kept counterpart is removed: it belonged to another evaluation). A CSV is
    never taken without that check."""
    if already_evaluated(out, spec, checkpoint, episodes, seed, cfg, sha, neighbour_svo, source_sha, agents):
        return True
    if reuse_from is None or not already_evaluated(Path(reuse_from), spec, checkpoint, episodes, seed, cfg, sha,
                                                   neighbour_svo, source_sha, agents):
        return False
    from .checkpoint import atomic_write_bytes

    for name in (f"eval-{slug(spec)}.csv", f"agents-{slug(spec)}.csv"):
        kept = Path(reuse_from) / name
        if kept.exists():
            atomic_write_bytes(Path(out) / name, kept.read_bytes())
        else:  # only an optional agents CSV can be missing here (agents=False)
            (Path(out) / name).unlink(missing_ok=True)
    return True


def _sha(path) -> str:
    from .checkpoint import sha256

    return sha256(Path(path))


def evaluate_sources(cfg: EnvConfig, checkpoint: str, sources: list[str], episodes: int, seed: int, out: Path,
                     device: str = "cpu", progress: bool = True, reuse: bool = False, metadata: dict | None = None,
                     reuse_from: Path | None = None) -> None:
    """One evaluation per source, all on seeds seed .. seed + episodes - 1, CSVs into `out` (their metadata
    line holds `metadata` too); with `reuse`, sources whose CSVs already hold exactly this evaluation are not
    run again, in `out` or else in `reuse_from` (copied into `out`: `reused`)."""
    from .env import SVOEnv
    from .evaluate import CheckpointRun, evaluate_checkpoint
    from .recognition import source as _recog  # noqa: F401 (registers recog:PATH and recog-mean:PATH)
    from .svo_sources import check_held_out, parse_source

    parsed = [parse_source(s) for s in sources]  # every spec checked before SUMO starts
    for src in parsed:  # a recognition network never scores the episodes of its own dataset (reused CSVs neither)
        check_held_out(src, seed, episodes, cfg.scenario)
    sha = _sha(checkpoint) if reuse else ""  # once for every source's check
    todo = [(spec, src) for spec, src in zip(sources, parsed)
            if not (reuse and reused(out, reuse_from, spec, checkpoint, episodes, seed, cfg, sha,
                                     source_sha=getattr(src, "fingerprint", None)))]
    if not todo:
        return
    env = SVOEnv(cfg)
    try:
        evaluate_checkpoint(env, checkpoint, [CheckpointRun(src, str(out / f"eval-{slug(spec)}.csv"),
                                                            str(out / f"agents-{slug(spec)}.csv")) for spec, src in todo],
                            episodes, seed, device=device, progress=progress, metadata=metadata)
    finally:
        env.close()


def check_csv_held_out(out: Path, sources: list[str], scenario: str) -> None:
    """A report recomputed from CSVs holds to the rule an evaluation does: a recognition source's CSV whose
    episode seeds overlap that network's dataset (on the same map) is refused, before any report is written."""
    from .recognition import source as _recog  # noqa: F401 (registers recog:PATH and recog-mean:PATH)
    from .svo_sources import check_held_out, parse_source

    for spec in sources:
        src = parse_source(spec)
        if getattr(src, "check_held_out", None) is None:
            continue
        episodes = _read(out, spec)[0]
        if "seed" not in episodes or episodes["seed"].isna().any():
            raise ConfigError(f"{out / f'eval-{slug(spec)}.csv'}: no episode seed in every row, so its episodes cannot "
                              "be checked against the recognition dataset's; evaluate again without --from-csv")
        maps = episodes["scenario"] if "scenario" in episodes else episodes["seed"].map(lambda _: scenario)
        by_map = episodes.groupby(maps)["seed"]
        for name, seeds in by_map:  # the map each episode ran on, as the CSV says
            for run in _seed_runs(sorted(set(seeds.astype(int)))):
                check_held_out(src, run[0], len(run), str(name))


def _seed_runs(seeds: list[int]) -> list[list[int]]:
    """Sorted distinct seeds cut into runs of consecutive ones ([0, 1, 2, 7] -> [[0, 1, 2], [7]])."""
    runs: list[list[int]] = []
    for s in seeds:
        if runs and s == runs[-1][-1] + 1:
            runs[-1].append(s)
        else:
            runs.append([s])
    return runs


def _read(out: Path, source: str):
    import pandas as pd

    ep, ag = out / f"eval-{slug(source)}.csv", out / f"agents-{slug(source)}.csv"
    for p in (ep, ag):
        if not p.exists():
            raise ConfigError(f"{p} is missing: run `sumo-svo voi` without --from-csv to evaluate source {source!r}")
    return pd.read_csv(ep, comment="#"), pd.read_csv(ag, comment="#")


def yield_counts(agents, window_steps: float) -> tuple[np.ndarray, np.ndarray]:
    """Per episode (in episode order): pairs of agents on different routes that passed the same conflict
    point within `window_steps` decisions of each other (at different steps, with different SVOs), and how
    many of those pairs the lower-SVO agent passed first."""
    episodes = sorted(agents["episode"].unique())
    lower_first, pairs = np.zeros(len(episodes)), np.zeros(len(episodes))
    passed = agents[(agents["conflict_step"] >= 0) & agents["conflict"].notna() & (agents["conflict"] != "")]
    by_episode = dict(tuple(passed.groupby("episode")))
    for e, ep in enumerate(episodes):
        g = by_episode.get(ep)
        if g is None:
            continue
        for _, c in g.groupby("conflict"):
            step, svo, route = c["conflict_step"].to_numpy(), c["svo"].to_numpy(), c["route"].to_numpy()
            ds = step[:, None] - step[None, :]
            contest = (np.abs(ds) <= window_steps) & (ds != 0) & (route[:, None] != route[None, :]) & (svo[:, None] < svo[None, :])
            pairs[e] += contest.sum()
            lower_first[e] += (contest & (ds < 0)).sum()
    return lower_first, pairs


def svo_spread(agents, resamples: int, seed: int) -> dict:
    """Success, speed and arrival (%) per SVO bin, and the speed gap highest - lowest bin with an interval
    from resampling episodes (agents of one episode are not independent)."""
    edges = np.linspace(0.0, 1.0, SVO_BINS + 1)
    b = np.clip(np.digitize(agents["svo"].to_numpy(), edges[1:-1]), 0, SVO_BINS - 1)
    bins = []
    for k in range(SVO_BINS):
        g = agents[b == k]
        bins.append({"bin": f"{edges[k]:.1f}-{edges[k + 1]:.1f}", "agents": int(len(g)),
                     "success": 100 * float(g["success"].mean()), "speed": 100 * float(g["speed"].mean()),
                     "arrived": 100 * float(g["arrived"].mean())})
    # Per episode: speed sums and counts in the top and bottom bins, resampled by episode.
    episodes = agents["episode"].to_numpy()
    uniq, inv = np.unique(episodes, return_inverse=True)
    speed = agents["speed"].to_numpy()
    sums = np.zeros((2, len(uniq)))
    counts = np.zeros((2, len(uniq)))
    for row, k in enumerate((SVO_BINS - 1, 0)):
        m = b == k
        np.add.at(sums[row], inv[m], speed[m])
        np.add.at(counts[row], inv[m], 1)
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, len(uniq), size=(resamples, len(uniq)))
    s, c = sums[:, idx].sum(-1), counts[:, idx].sum(-1)
    gaps = 100 * (s[0] / np.maximum(c[0], 1) - s[1] / np.maximum(c[1], 1))
    gap = 100 * (sums[0].sum() / max(counts[0].sum(), 1) - sums[1].sum() / max(counts[1].sum(), 1))
    lo, hi = np.quantile(gaps, [0.025, 0.975])
    return {"bins": bins, "speed_gap": (float(gap), float(lo), float(hi))}


def _fmt(m: float, lo: float, hi: float, sign: bool = False) -> str:
    return f"{m:+.1f} [{lo:+.1f}, {hi:+.1f}]" if sign else f"{m:.1f} [{lo:.1f}, {hi:.1f}]"


def report(out: Path, sources: list[str], decision_dt: float, window: float = 3.0, resamples: int = 10_000,
           seed: int = 0, title: str = "") -> tuple[str, dict]:
    """The value-of-information tables (markdown) and their numbers, from the CSVs in `out`."""
    data = {s: _read(out, s) for s in sources}
    ref = sources[0]
    ref_ep = data[ref][0]
    for s in sources[1:]:
        ep = data[s][0]
        if list(ep["seed"]) != list(ref_ep["seed"]):
            raise ConfigError(f"{out}: source {s!r} was evaluated on other episode seeds than {ref!r}; "
                              "a paired comparison needs the same seeds (rerun without --from-csv)")
    numbers: dict = {"checkpoint": title, "episodes": int(len(ref_ep)), "reference": ref, "sources": {}}
    lines = [f"Paired evaluation{(' of ' + title) if title else ''}: {len(ref_ep)} episodes, seeds "
             f"{int(ref_ep['seed'].min())}-{int(ref_ep['seed'].max())}, the same for every source; "
             f"differences from `{ref}` with paired bootstrap 95 % intervals over episodes.", "",
             "| neighbour SVOs | success (%) | crash (%) | speed (%) | success - ref | crash - ref | speed - ref |",
             "|---|---|---|---|---|---|---|"]
    for s in sources:
        ep = data[s][0]
        cells, entry = [], {}
        for m in METRICS:
            mean, lo, hi = bootstrap_mean(ep[m].to_numpy(), resamples, seed)
            cells.append(_fmt(mean, lo, hi))
            entry[m] = (mean, lo, hi)
        for m in METRICS:
            if s == ref:
                cells.append("")
                continue
            d = paired_difference(ep[m].to_numpy(), ref_ep[m].to_numpy(), resamples, seed)
            entry[f"{m}_diff"] = d
            cells.append(_fmt(*d, sign=True))
        numbers["sources"][s] = entry
        lines.append(f"| `{s}` | " + " | ".join(cells) + " |")

    recog = [x for x in sources if "recog_error" in data[x][0] and data[x][0]["recog_error"].notna().any()]
    if recog:
        lines += ["", "Recognition error of the estimating sources (per episode the mean over steps of the mean "
                  "|phi_hat - phi| over the step's valid pairs; chance, always 0.5: 0.25):", "",
                  "| neighbour SVOs | recognition error |", "|---|---|"]
        for x in recog:
            e = bootstrap_mean(data[x][0]["recog_error"].dropna().to_numpy(), resamples, seed)
            numbers["sources"][x]["recog_error"] = e
            lines.append(f"| `{x}` | {e[0]:.4f} [{e[1]:.4f}, {e[2]:.4f}] |")

    window_steps = window / decision_dt
    lines += ["", f"Behaviour by the agent's own SVO (per-agent rows). Yielding: of two agents on different routes "
              f"that pass the same conflict point within {window:g} s, the share where the lower-SVO agent passes "
              "first (50 % = no order; intervals resample episodes).", "",
              "| neighbour SVOs | " + " | ".join(f"speed {b}" for b in _bin_names()) + " | speed gap top - bottom bin | "
              "success by bin | lower SVO passes first (%) | contested pairs |",
              "|---|" + "---|" * (SVO_BINS + 4)]
    for s in sources:
        ag = data[s][1]
        spread = svo_spread(ag, resamples, seed)
        k, n = yield_counts(ag, window_steps)
        y = ratio_bootstrap(k, n, resamples, seed)
        entry = numbers["sources"][s]
        entry.update(bins=spread["bins"], speed_gap=spread["speed_gap"], lower_svo_first=y, contested_pairs=int(n.sum()))
        speeds = " | ".join(f"{b['speed']:.1f}" for b in spread["bins"])
        succ = " ".join(f"{b['success']:.0f}" for b in spread["bins"])
        yc = "-" if not n.sum() else _fmt(100 * y[0], 100 * y[1], 100 * y[2])
        lines.append(f"| `{s}` | {speeds} | {_fmt(*spread['speed_gap'], sign=True)} | {succ} | {yc} | {int(n.sum())} |")
    return "\n".join(lines), numbers


def _bin_names() -> list[str]:
    edges = np.linspace(0.0, 1.0, SVO_BINS + 1)
    return [f"{edges[k]:.1f}-{edges[k + 1]:.1f}" for k in range(SVO_BINS)]


def run_voi(cfg: EnvConfig, checkpoint: str, sources: list[str], episodes: int, seed: int, out: str | Path,
            device: str = "cpu", from_csv: bool = False, window: float = 3.0, resamples: int = 10_000,
            progress: bool = True, reuse: bool = False, metadata: dict | None = None,
            reuse_from: str | Path | None = None) -> str:
    if episodes < 1:
        raise ConfigError(f"--episodes {episodes}: need at least 1")
    if resamples < 100:
        raise ConfigError(f"--resamples {resamples}: need at least 100 for a 95 % interval")
    if len(set(sources)) != len(sources) or not sources:
        raise ConfigError(f"--sources {sources}: give each source once (the first is the reference)")
    slugs = [slug(x) for x in sources]
    if len(set(slugs)) != len(slugs):
        raise ConfigError(f"--sources {sources}: two of them would share the file names {slugs}; evaluate them "
                          "into different --out folders (or give the checkpoints distinct folder names)")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    if from_csv:
        check_csv_held_out(out, sources, cfg.scenario)
    else:
        evaluate_sources(cfg, checkpoint, sources, episodes, seed, out, device, progress, reuse, metadata,
                         Path(reuse_from) if reuse_from else None)
    text, numbers = report(out, sources, cfg.decision_dt, window, resamples, title=str(checkpoint))
    from .checkpoint import atomic_write_bytes

    atomic_write_bytes(out / "voi.md", (text + "\n").encode())
    atomic_write_bytes(out / "voi.json", json.dumps(numbers, indent=1).encode())
    return text
