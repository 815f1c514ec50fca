"""Load a trained recognition network: what the recog:PATH source (evaluation) needs, without the
recognition trainer's imports (optimiser, dataset, run folders)."""
from __future__ import annotations

from pathlib import Path

import torch

from .. import checkpoint as ckpt
from ..errors import ConfigError
from ..nn.recognition import RecognitionNetwork

RECOG_KIND = "recognition"
"""The `kind` of a recognition checkpoint's manifest."""


def load_recognition(path: str | Path, device: str = "cpu", static_table: dict | None = None,
                     variant: str | None = None) -> tuple[RecognitionNetwork, dict]:
    """A trained recognition network and its manifest. `variant`, when given, must match."""
    from ..config import RecognitionModelConfig

    path = Path(path)
    state, manifest = ckpt.load(path)
    if manifest.get("kind") != RECOG_KIND:
        raise ckpt.IncompatibleCheckpointError(f"{path} is not a recognition checkpoint (kind {manifest.get('kind')!r}); "
                                               "train one with `sumo-svo train-recog`")
    if variant is not None and manifest["model"]["variant"] != variant:
        raise ckpt.IncompatibleCheckpointError(f"{path} is a {manifest['model']['variant']!r} recognition network, "
                                               f"not {variant!r}")
    if static_table is None:
        raise ConfigError("load_recognition needs the map's polyline table (env.features.static_table())")
    cfg = RecognitionModelConfig(**manifest["model"])
    table = {k: torch.as_tensor(v) for k, v in static_table.items()}
    net = RecognitionNetwork(cfg, table, manifest["observation"]["perception_range"], manifest["observation"]["history"])
    try:
        net.load_state_dict(state["model"])
    except RuntimeError as exc:
        raise ckpt.IncompatibleCheckpointError(f"{path}: the saved network does not fit ({exc})") from None
    net.to(torch.device(device)).eval()
    return net, manifest
