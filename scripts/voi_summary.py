"""One line per checkpoint from `sumo-svo voi` reports (voi.json): the value-of-information summary of
docs/RESULTS.md (a thin wrapper over sumo_svo.analysis.voi; the same as `sumo-svo table voi`).

Usage: python scripts/voi_summary.py LABEL=docs/results/voi/RUN [LABEL=...]
"""
from __future__ import annotations

import sys

from sumo_svo.analysis.voi import voi_summary
from sumo_svo.config import ConfigError


def main(argv: list[str]) -> None:
    try:
        print(voi_summary(argv))
    except ConfigError as exc:
        raise SystemExit(f"error: {exc}") from None


if __name__ == "__main__":
    main(sys.argv[1:])
