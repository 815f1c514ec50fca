"""Recognition runs as a table, from their checkpoints' manifests and train.csv (a thin wrapper over
sumo_svo.analysis.recognition; the same as `sumo-svo table recog`).

Usage: python scripts/recog_table.py checkpoints/recog-bottleneck-sparse-full checkpoints/recog-bottleneck-sparse-wo-map ...
"""
from __future__ import annotations

import sys

from sumo_svo.analysis.recognition import runs_table
from sumo_svo.config import ConfigError


def main(folders: list[str]) -> None:
    try:
        print(runs_table(folders))
    except ConfigError as exc:
        raise SystemExit(f"error: {exc}") from None


if __name__ == "__main__":
    main(sys.argv[1:])
