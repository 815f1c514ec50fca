"""The registry of training methods: what each learns from and which SVO inputs it sees.

A method is one `Method` entry. The trainer, the replay memory and the command line read it; nothing
else branches on a method's name. Adding a method (CoPO, Recog) is one entry here plus, if it needs
them, its extra losses in its own module.

- `ego_svo`: the ego's own slot holds its true SVO (`[svo, 1]`), else `[0, 0]`.
- `training_source`: the SVO source (svo_sources.py) that fills the neighbour slots during training and,
  by default, at evaluation.
- `learner`: the learning algorithm, "module:Class" of a class following rl/learner.py's `Learner`
  protocol (imported by the trainer only; evaluation never needs it).
- `reward(terms)`: the per-transition training reward from the named terms of a step
  (`REWARD_TERMS`: "mixed" = the SVO-mixed R_i, "own" = the individual r_i, "neighbour_mean" = r^s_i,
  "group_mean" = the mean r of the agent and its learned neighbours within d (its own crash penalty paid
  in full, outside the mean, under reward.own_penalty="full"), "global_mean" = the mean r of every acting
  agent).
- `env_settings`: per scenario ("*": every scenario, before its own), `env.` overrides its training runs need (applied by `train_config` before the
  user's own `--set`, which win), e.g. copo-fixed's SVO distribution.
  The replay memory keeps STORED_TERMS next to the training reward, so a method that needs them
  separately (CoPO's neighbour and global critics) finds them there.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .errors import ConfigError
from .svo_sources import SVOSource, fill_ego, neighbour_slots, parse_source, true_svo_inputs

REWARD_TERMS = ("mixed", "own", "neighbour_mean", "group_mean", "global_mean")
STORED_TERMS = ("own", "neighbour_mean", "group_mean", "global_mean")
"""Terms stored per transition besides the training reward."""


@dataclass(frozen=True)
class Method:
    name: str
    summary: str
    ego_svo: bool
    training_source: str
    reward: Callable[[dict[str, np.ndarray]], np.ndarray]
    learner: str = "sumo_svo.rl.sac:SAC"
    env_settings: dict[str, tuple[str, ...]] | None = None

    def source(self) -> SVOSource:
        """A fresh instance of the training-time neighbour source."""
        return parse_source(self.training_source)


METHODS: dict[str, Method] = {}


def register(method: Method) -> Method:
    if method.name in METHODS:
        raise ValueError(f"method {method.name!r} is registered twice")
    METHODS[method.name] = method
    return method


register(Method(
    "truesvo", "SVO-mixed reward R_i; sees its own and its neighbours' true SVOs",
    ego_svo=True, training_source="true", reward=lambda t: t["mixed"]))
register(Method(
    "ownsvo", "SVO-mixed reward R_i like truesvo, but sees only its own SVO: the neighbours' slots hold [0, 0] "
    "(the training-time control for the value of knowing the neighbours' SVOs)",
    ego_svo=True, training_source="none", reward=lambda t: t["mixed"]))
register(Method(
    "macad", "selfish: learns from its own r_i (phi = 0); sees no SVO at all ([0, 0] in every slot)",
    ego_svo=False, training_source="none", reward=lambda t: t["own"]))


register(Method(
    "copo-fixed", "the paper's CoPO row after the authors' code: learns from the mean reward of itself and its "
    "learned neighbours within d (its own crash penalty paid in full, as for the SVO methods, unless "
    "env.reward.own_penalty=mixed: the authors' form); sees only its own SVO, redrawn every decision from a fixed normal (bottleneck "
    "N(0.8, 0.05), merge N(0.5, 0.05)); no learned coordination factor, no extra critics",
    ego_svo=True, training_source="none", reward=lambda t: t["group_mean"],
    env_settings={"bottleneck": ("svo=normal:0.8,0.05", "svo_redraw=true"),
                  "merge": ("svo=normal:0.5,0.05", "svo_redraw=true")}))


register(Method(
    "copo", "CoPO (Peng et al. 2021) off-policy: each agent's learned local coordination factor phi ~ N(mu, sigma) in "
    "its own SVO slot, nobody's SVO; twin Q on its own reward, Q on the neighbour mean (0 with no neighbour, as the "
    "original), Q on the global mean; the actor follows cos Q_ego + sin Q_nei, (mu, sigma) follow the global "
    "objective's meta-gradient (rl/copo.py, docs/copo.md)",
    ego_svo=False, training_source="none", reward=lambda t: t["own"], learner="sumo_svo.rl.copo:CoPO",
    env_settings={"*": ("reward.no_neighbour=zero", "reward.include_self=false")}))


def training_env_settings(method: Method, scenario: str) -> list[str]:
    """The `env.KEY=VALUE` overrides a method's training runs on `scenario` take before the user's own."""
    from pathlib import Path

    settings = method.env_settings or {}
    return [f"env.{s}" for s in (*settings.get("*", ()), *settings.get(Path(str(scenario)).name, ()))]


def get_method(name: str) -> Method:
    """The registered method `name`, or a ConfigError listing the known ones: the one place a method
    name is checked."""
    try:
        return METHODS[name]
    except KeyError:
        raise ConfigError(f"unknown method {name!r}: use one of {', '.join(METHODS)}") from None


def reward_terms(result) -> dict[str, np.ndarray]:
    """The named reward terms of an environment step (StepResult), (N,) each."""
    terms = result.info["reward_terms"]
    return {"mixed": result.reward, "own": terms["total"], "neighbour_mean": terms["neighbour_mean"],
            "group_mean": terms["group_mean"], "global_mean": terms["global_mean"]}


def svo_inputs(obs: dict[str, np.ndarray], method: Method | str, source: SVOSource | None = None,
               rows: np.ndarray | None = None, env=None, ego: np.ndarray | None = None) -> np.ndarray:
    """(..., V, 2) float32 [svo, known] per vehicle slot: the ego slot by the method, the neighbour slots
    by `source` (default: the method's training source). `rows` (the live agents the observation rows
    belong to) and `env` are passed to sources that need them. `ego` (n,), when given, is written into
    the ego slots instead (an ego input: CoPO's coordination factors, svo_sources.parse_ego)."""
    m = get_method(method) if isinstance(method, str) else method
    out = true_svo_inputs(obs, ego=m.ego_svo)
    out[neighbour_slots(obs)] = 0.0
    (source or _training_source(m)).fill(out, obs, rows, env)
    if ego is not None:
        fill_ego(out, np.asarray(ego, dtype=np.float32))
    return out


_SOURCES: dict[str, SVOSource] = {}


def _training_source(m: Method) -> SVOSource:
    # Training sources are stateless (true, none); one instance each serves every call.
    src = _SOURCES.get(m.name)
    if src is None:
        src = _SOURCES[m.name] = m.source()
    return src
