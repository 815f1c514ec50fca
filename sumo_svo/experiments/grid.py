"""The run grid of an experiment: methods x scenarios x training seeds x named recipes, from a small TOML
file or the command line, expanded into runs with their folders and their training configs; and the
rule that decides whether a committed run (checkpoints/<name>) is the same recipe and can be used as is.

A grid file (every key optional; the command line overrides it):

    methods = ["truesvo", "macad"]
    scenarios = ["bottleneck"]
    seeds = [0, 1, 2]
    steps = 100000           # training budget in decisions
    svo = "random"           # or "choice:0,1"
    episodes = 200           # paired evaluation episodes of each best.pt, from eval_seed
    eval_seed = 100000       # held out: training episode k of a seed-s run is reset with seed s + k
    reference = "macad"      # the tables' reference method (default: the last method)
    train = true             # false: evaluate what exists (run folders, committed runs), train nothing

    [sources]                # neighbour-SVO sources evaluated besides each method's own (sumo-svo voi --sources);
    truesvo = ["constant:0.5", "none", "recog:checkpoints/recog-{scenario}-s{seed}-full/best.pt"]
                             # {scenario}, {seed}: the run's (each seed's policy has a recognition network of its own)

    [recipes.default]        # named `sumo-svo train --set` lists; "default" adds nothing to the names
    set = []
    [recipes.d15]
    set = ["env.reward.neighbour_distance=15"]

Run folder names: <scenario>-<method>[-<svo tag>][-<recipe>]-s<seed>, the svo tag "" under svo=random
and e.g. "-choice01" for choice:0,1 (the names of the committed runs).
"""
from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import ConfigError

MIXING_KEYS = ("neighbour_distance", "own_penalty", "include_self", "no_neighbour")
"""Reward settings that only mix the agents' rewards: no part of what a selfish method (MACAD) learns."""

NOT_LEARNED = {"save_buffer", "env.gui", "env.fcd_output", "env.sumo_backend"}
"""Config keys besides the bookkeeping that change nothing learned."""

QUICK_SET = ["sac.learning_starts=100", "sac.batch_size=64", "sac.buffer_size=20000", "eval_every=0", "eval_episodes=2",
             "eval_agents=8", "checkpoint_every=200", "save_buffer=false", "env.horizon=60"]
"""`sumo-svo sweep --quick`: past the first updates within a few hundred decisions, short episodes."""


def load_toml(path: str | Path, what: str) -> dict:
    """The tables of a TOML file, or a ConfigError naming `what` and the file."""
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        import tomli as tomllib
    path = Path(path)
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"{what} {path} does not exist") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{what} {path}: {exc}") from None


@dataclass
class Grid:
    methods: list[str] = field(default_factory=lambda: ["truesvo", "macad"])
    scenarios: list[str] = field(default_factory=lambda: ["bottleneck"])
    seeds: list[int] = field(default_factory=lambda: [0, 1, 2])
    recipes: dict[str, list[str]] = field(default_factory=lambda: {"default": []})
    """Recipe name -> `--set KEY=VALUE` overrides of the training config."""
    steps: int = 100_000
    svo: str = "random"
    episodes: int = 200
    eval_seed: int = 100_000
    """Evaluation episode k is reset with seed eval_seed + k: held out from the training episodes (seed s + k
    of a seed-s run, a few thousand at most) and from the recognition datasets (0 up)."""
    reference: str | None = None
    """The tables' reference method (None: the last of `methods`)."""
    agents: int = 20
    """Agents per evaluation episode."""
    sources: dict[str, list[str]] = field(default_factory=dict)
    """Method -> neighbour-SVO sources evaluated besides the method's own ("{scenario}" and "{seed}" become
    the run's scenario name and training seed), each into <run>/voi/eval-<source>.csv on the same episodes."""
    train: bool = True
    """False: nothing is trained: runs with neither a finished run folder nor a committed run of the same
    recipe are skipped (listed)."""
    name: str | None = None
    """The grid file's stem: it names the sweep's tables (<runs>/seeds-<name>-<group>.md), so that grids
    sharing a runs folder keep their own."""

    @classmethod
    def from_toml(cls, path: str | Path) -> "Grid":
        grid = cls.from_dict(load_toml(path, "grid file"), f"grid file {path}")
        grid.name = Path(path).stem
        return grid

    @classmethod
    def from_dict(cls, data: dict, where: str = "the grid") -> "Grid":
        """A grid from a grid file's keys (`where` names it in errors)."""
        data = dict(data)
        path = where
        known = {"methods", "scenarios", "seeds", "recipes", "steps", "svo", "episodes", "eval_seed", "reference", "agents",
                 "sources", "train"}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ConfigError(f"{path}: unknown keys {unknown}; known: {sorted(known)}")
        if "recipes" in data:
            recipes = {}
            for name, body in data["recipes"].items():
                if not isinstance(body, dict) or set(body) - {"set"}:
                    raise ConfigError(f"{path}: [recipes.{name}] takes one key, set = [\"KEY=VALUE\", ...]")
                recipes[name] = [str(s) for s in body.get("set", [])]
            data["recipes"] = recipes
        return cls(**data)

    def validate(self) -> "Grid":
        from ..methods import get_method

        for m in self.methods:
            get_method(m)  # names the registered methods on a typo
        for name, items in (("methods", self.methods), ("scenarios", self.scenarios), ("seeds", self.seeds),
                            ("recipes", list(self.recipes))):
            if not items:
                raise ConfigError(f"the grid has no {name}")
            if len(set(items)) != len(items):
                raise ConfigError(f"the grid repeats one of its {name}: {items}")
        for method, extra in self.sources.items():
            if method not in self.methods or not isinstance(extra, list):
                raise ConfigError(f"[sources] {method} = {extra!r}: give a list of sources for one of the methods {self.methods}")
        if self.reference is not None and self.reference not in self.methods:
            raise ConfigError(f"reference {self.reference!r}: not one of the methods {self.methods}")
        for key, least in (("steps", 1), ("episodes", 1), ("eval_seed", 0), ("agents", 1)):
            if getattr(self, key) < least:
                raise ConfigError(f"{key} {getattr(self, key)}: need at least {least}")
        for name in self.recipes:
            if not name or any(c in name for c in "/ "):
                raise ConfigError(f"recipe name {name!r}: use letters, digits, '-' or '_' (it becomes part of a folder name)")
        return self

    def runs(self) -> list["Run"]:
        """The grid's runs, scenario by scenario, recipe, seed, then method (the sweep's tie order: trainings
        stopped part-way start first, the fewest decisions left first, sweep.plan)."""
        return [Run(sc, m, seed, recipe, self) for sc in self.scenarios for recipe in self.recipes
                for seed in self.seeds for m in self.methods]


def run_sources(run: "Run") -> list[str]:
    """The neighbour-SVO sources a run's evaluation covers: the method's own first (TrueSVO: true, then noise,
    its value of information), then the grid's extra sources for the method."""
    from ..methods import get_method

    method = get_method(run.method)
    own = ["true", "noise"] if method.training_source == "true" else [method.training_source]
    extra = [s.format(scenario=Path(run.scenario).name, seed=run.seed) for s in run.grid.sources.get(run.method, [])]
    return own + [s for s in extra if s not in own]


NETWORK_SOURCES = ("recog", "recog-mean")
"""Source prefixes whose argument is a network file (recog:PATH, recog-mean:PATH)."""


def missing_networks(sources: list[str]) -> list[str]:
    """The sources of `sources` that name a network file which does not exist (yet): a stage-2 network not
    trained or not kept. The sweep evaluates the other sources and notes these, rather than failing the
    whole evaluation of the run."""
    out = []
    for spec in sources:
        prefix, _, path = spec.partition(":")
        if prefix in NETWORK_SOURCES and path and not Path(path).exists():
            out.append(spec)
    return out


def svo_tag(svo: str) -> str:
    return "" if svo == "random" else "-" + svo.replace(":", "").replace(",", "")


@dataclass
class Run:
    scenario: str
    method: str
    seed: int
    recipe: str
    grid: Grid

    @property
    def group(self) -> str:
        """The name of the table this run belongs to: the scenario, svo tag and recipe."""
        return f"{Path(self.scenario).name}{svo_tag(self.grid.svo)}{'' if self.recipe == 'default' else '-' + self.recipe}"

    @property
    def name(self) -> str:
        return f"{Path(self.scenario).name}-{self.method}{svo_tag(self.grid.svo)}" \
               f"{'' if self.recipe == 'default' else '-' + self.recipe}-s{self.seed}"

    @property
    def sets(self) -> list[str]:
        return list(self.grid.recipes[self.recipe])

    def train_argv(self, out: Path, threads: int | None) -> list[str]:
        argv = ["train", "--scenario", self.scenario, "--method", self.method, "--seed", str(self.seed),
                "--steps", str(self.grid.steps), "--svo", self.grid.svo]
        for s in self.sets:
            argv += ["--set", s]
        if threads:
            argv += ["--set", f"threads={threads}"]
        return argv + ["--out", str(out), "--resume", "--quiet"]

    def wanted_config(self, train_config: Callable[[list[str]], Any]):
        """The TrainConfig `sumo-svo train` builds for this run; `train_config` maps a `train` argv to it
        (the CLI's own, handed over by it: this layer sits below the CLI)."""
        return train_config(self.train_argv(Path("unused"), None))


def learns_own_reward_only(method: str) -> bool:
    """True for a method whose training reward is the agent's own and whose learner reads nothing else of
    the step (SAC; CoPO's critics read the neighbour and global terms): settings that mix rewards do not matter."""
    import numpy as np

    from ..methods import REWARD_TERMS, get_method

    m = get_method(method)
    terms = {k: np.array([float(i)]) for i, k in enumerate(REWARD_TERMS)}
    return m.reward(terms) is terms["own"] and m.learner == "sumo_svo.rl.sac:SAC"


def committed_differences(folder: Path, want) -> tuple[dict, dict] | None:
    """None when `folder` holds no finished run (best.pt and config.json); else (what-is-learned
    differences, bookkeeping differences) between its config and `want` (a TrainConfig), each
    {dotted key: (saved, wanted)}. The budget counts as learned."""
    from ..config import TrainConfig
    from ..runs import BOOKKEEPING, config_diff, learned_config

    if not ((folder / "best.pt").exists() and (folder / "config.json").exists()):
        return None
    saved = learned_config(TrainConfig.from_saved(json.loads((folder / "config.json").read_text())))
    diff = config_diff(saved, learned_config(want))
    ignore = set(NOT_LEARNED)
    if learns_own_reward_only(want.method):
        ignore |= {f"env.reward.{k}" for k in MIXING_KEYS}
    learned = {k: v for k, v in diff.items() if k not in ignore and k not in BOOKKEEPING}
    kept = {k: v for k, v in diff.items() if k in BOOKKEEPING and k not in ("device", "threads", "tensorboard")}
    return learned, kept
