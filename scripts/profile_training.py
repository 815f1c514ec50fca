"""Where a running training spends its time: a py-spy sample of the trainer process, summed by part of the
decision loop (learner update, replay sampling, acting, environment step, ...).

Usage (py-spy is not a dependency: .venv/bin/pip install py-spy):
    .venv/bin/py-spy record --pid PID --duration 60 --format raw --output prof.txt --nonblocking
    python scripts/profile_training.py prof.txt
"""
from __future__ import annotations

import sys
from collections import Counter

PARTS = [  # (label, a function name in the stack, the file it lives in); the first match wins
    ("learner update", "update", "rl/sac.py"),
    ("replay sampling", "sample", "rl/buffer.py"),
    ("acting (forward)", "act", "rl/sac.py"),
    ("policy inputs", "policy_inputs", "tensors.py"),
    ("environment step", "step", "env.py"),
    ("replay insert", "add_step", "rl/buffer.py"),
    ("evaluation", "evaluate", "rl/trainer.py"),
    ("episode reset", "reset", "env.py"),
    ("checkpoint", "save_checkpoint", "rl/trainer.py"),
]


def summarise(path: str) -> list[tuple[str, float]]:
    counts, total = Counter(), 0
    for line in open(path, encoding="utf-8"):
        stack, _, n = line.rstrip("\n").rpartition(" ")
        if not stack or not n.isdigit():
            continue
        total += int(n)
        frames = stack.split(";")
        part = next((label for label, name, where in PARTS
                     if any(f.split(" (")[0].rpartition(".")[2] == name and where in f for f in frames)), "other")
        counts[part] += int(n)
    return [(k, 100.0 * v / max(total, 1)) for k, v in counts.most_common()]


if __name__ == "__main__":
    for label, share in summarise(sys.argv[1]):
        print(f"{label:20s} {share:5.1f} %")
