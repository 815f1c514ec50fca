"""Success against a shared SVO (the paper's Fig. 3): one checkpoint evaluated with every agent given the
same fixed SVO phi (and, for a policy with an ego input such as CoPO, phi as every agent's coordination
factor: it never reads the episode's SVOs), for each phi of a list, all on the same episode seeds (paired across phi and across
checkpoints evaluated with the same seeds). `neighbour_svo` (a source spec, e.g. `recog:PATH`) replaces
what fills the neighbours' SVO slots: Recog's curve is TrueSVO's checkpoint with its network's estimates of
the shared value in place of the true ones.

Outputs in `out/`: `eval-svo<phi>.csv` and `agents-svo<phi>.csv` per value; `sumo-svo table shared-svo`
and `sumo-svo plot shared-svo` draw the figure from them (sumo_svo.analysis.shared_svo). With `reuse`, a
value whose CSVs already hold exactly this evaluation is not run again.
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

from .config import ConfigError, EnvConfig

DEFAULT_VALUES = tuple(round(0.1 * k, 1) for k in range(11))
"""phi = 0, 0.1, ..., 1 (the paper's Fig. 3)."""


def value_spec(phi: float) -> str:
    """The file stem of one value: 'svo0.3'."""
    return f"svo{phi:g}"


def evaluate_shared_svo(cfg: EnvConfig, checkpoint: str, values: list[float], episodes: int, seed: int, out: str | Path,
                        device: str = "cpu", progress: bool = True, reuse: bool = False,
                        metadata: dict | None = None, reuse_from: str | Path | None = None,
                        neighbour_svo: str | None = None) -> list[Path]:
    """Evaluate `checkpoint` with svo = phi for each phi of `values` (cfg's other settings kept); returns the
    per-episode CSVs in the order of `values`. `neighbour_svo`: the source of the neighbours' SVO slots (None:
    the method's own). With `reuse`, a value whose CSVs in `out`, or else in `reuse_from` (copied, after the
    same check, which includes the source: a network source by its file's SHA-256), already hold this
    evaluation is not run again."""
    from .checkpoint import sha256
    from .env import SVOEnv
    from .evaluate import CheckpointRun, evaluate_checkpoint
    from .recognition import source as _recog  # noqa: F401 (registers recog:PATH and recog-mean:PATH)
    from .svo_sources import check_held_out, parse_source
    from .voi import reused

    if not values or len(set(values)) != len(values) or not all(0.0 <= v <= 1.0 for v in values):
        raise ConfigError(f"--values {values}: give distinct SVOs in [0, 1]")
    if episodes < 1:
        raise ConfigError(f"--episodes {episodes}: need at least 1")
    source = parse_source(neighbour_svo) if neighbour_svo else None  # a bad spec fails before SUMO starts
    if source is not None:  # a recognition network never scores the episodes of its own dataset
        check_held_out(source, seed, episodes, cfg.scenario)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    sha = sha256(Path(checkpoint)) if reuse else ""
    paths = []
    for phi in values:
        spec = value_spec(phi)
        phi_cfg = dataclasses.replace(cfg, svo=str(float(phi))).validate()
        csv, agents = out / f"eval-{spec}.csv", out / f"agents-{spec}.csv"
        paths.append(csv)
        if reuse and reused(out, Path(reuse_from) if reuse_from else None, spec, checkpoint, episodes, seed, phi_cfg, sha,
                            neighbour_svo=neighbour_svo, source_sha=getattr(source, "fingerprint", None),
                            agents=False):  # the figure reads the episode CSVs alone
            continue
        env = SVOEnv(phi_cfg)
        try:
            # A policy with an ego input (CoPO) takes phi as every agent's coordination factor too.
            evaluate_checkpoint(env, checkpoint, [CheckpointRun(source, str(csv), str(agents), shared_ego=float(phi))], episodes, seed,
                                device=device, progress=progress, metadata={"shared_svo": float(phi), **(metadata or {})})
        finally:
            env.close()
    return paths
