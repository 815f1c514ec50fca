"""The paper's experiment suite in one command (`sumo-svo reproduce`, `make reproduce`): Table I, Fig. 3 and
Figs. 4-5 regenerated from the committed checkpoints (or retrained first), every table and figure made
from the CSVs alone.

The suite is a TOML file (grids/reproduce.toml):

    [table1]        a sweep grid (grid.py's keys): methods x scenarios x seeds, evaluated on paired episodes,
                    with [table1.sources] for the extra neighbour-SVO rows (Recog, noise, constant:0.5)
    [fig3]          methods, the training seed whose best.pt is drawn, episodes per shared SVO, values
    [figs45]        the decision method and seed, the recognition variants {label = path with {scenario} and
                    {seed}, the decision run's training seed}, agent counts, episodes
    [stage2]        with `train`: samples, updates (other_seeds_updates: on the seeds but [figs45]'s), set
                    (train-recog overrides) of the retrained networks
    [paper]         the paper's Table I, quoted: <scenario>.<label> = [success, crash, speed]

Phases, each through the pool (local processes or Ray), each resumable (evaluations are reused when their
CSVs already hold them):
1. the sweep of [table1] into <out>/runs, or the `runs` folder given (committed runs of the same recipe are
   evaluated, not trained; with `train`, every run is trained there first, committed ones ignored; the run
   folders of an earlier sweep given as `runs` are used as they are, their evaluations reused);
   With `train`, stage 2 follows: the recognition dataset collected from the [figs45] decision run just
   trained and each [figs45] variant trained on it, and for every other training seed of that method the
   variants Table I's sources name with {seed} (a network learns the one policy whose data it saw), each
   into runs/recog-<scenario>-s<seed>-{data,<variant>}; then the sweep once more, which reuses every
   evaluation and adds the Recog rows with these networks (without `train`, the networks of a `runs`
   folder that holds them for every scenario and seed, else the committed ones);
2. Fig. 3: `sumo-svo shared-svo` of each [fig3] method's run, and Figs. 4-5: `sumo-svo recog-curves` of the
   [figs45] decision run with every variant;
3. the tables and figures from the CSVs: <out>/table1-<scenario>.md, fig3-<scenario>.{md,png},
   figs45-<scenario>.{md,png} with figs45-<scenario>-episode.png (one traced episode, the paper's Fig. 5),
   and <out>/README.md listing them with what ran.

`quick` shrinks everything to a smoke run of a few minutes (one scenario and seed, 4 episodes, 3 shared
SVOs, 2 recognition episodes; with `train`, 300-decision trainings and a 3,000-sample, 40-update stage 2).
"""
from __future__ import annotations

import dataclasses
import os
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import ConfigError
from ..pool import Pool, Task, TaskStopped
from .grid import QUICK_SET, Grid, Run, load_toml, missing_networks, run_sources
from .sweep import STOPPED, Commands, _cli, _rel, _say, run_sweep

LABELS = {"macad": "MACAD", "copo": "CoPO", "copo-fixed": "CoPO (fixed SVO)", "truesvo": "TrueSVO", "ownsvo": "ownsvo"}
"""Row labels of Table I; an unknown method is shown by its name."""
PAPER_METRICS = ("success", "crash", "speed")


@dataclass
class Suite:
    table1: Grid
    fig3_methods: list[str] = field(default_factory=lambda: ["macad", "copo", "truesvo"])
    fig3_seed: int = 0
    fig3_episodes: int = 200
    fig3_values: list[float] = field(default_factory=lambda: [round(0.1 * k, 1) for k in range(11)])
    fig3_sources: dict[str, list[str]] = field(default_factory=dict)
    """{[fig3] method: neighbour-SVO sources}: a curve each beside the method's own, its checkpoint with the
    source in the neighbours' slots ({scenario}, {seed}: the [fig3] seed), e.g. Recog's from TrueSVO's."""
    figs45_method: str = "truesvo"
    figs45_seed: int = 0
    figs45_variants: dict[str, str] = field(default_factory=dict)
    figs45_agents: list[int] = field(default_factory=lambda: [8, 10, 12, 14, 16, 18, 20])
    figs45_episodes: int = 200
    figs45_episode_seed: int = 20_000
    """Episode k of the recognition curves uses this + k: past the seeds 0-289 the recognition datasets
    were collected on, so the curves never score a network on its own training episodes."""
    stage2_samples: int = 800_000
    """With `train`: each recognition dataset, collected from a decision run of the [figs45] method (the
    authors' size)."""
    stage2_updates: int = 150_000
    """With `train`: the budget of each recognition variant (the authors' about 150,000; early stop on the
    validation error)."""
    stage2_other_seeds_updates: int | None = None
    """With `train`: the budget of the networks trained on the seeds other than the [figs45] seed (the full
    network of Table I's Recog rows alone); None: `stage2_updates`. grids/reproduce.toml gives 50,000, the
    budget of the committed networks of TrueSVO seeds 1 and 2 (docs/RESULTS.md, "Recog of every training
    seed, each on its own network")."""
    stage2_set: list[str] = field(default_factory=list)
    """With `train`: `train-recog --set` overrides (RecognitionTrainConfig fields), e.g. eval_every=1000."""
    stage2_seed: int = 0
    """With `train`: the recognition trainings' seed (`make recog`'s)."""
    paper: dict[str, dict[str, list[float]]] = field(default_factory=dict)

    @classmethod
    def from_toml(cls, path: str | Path) -> "Suite":
        data = load_toml(path, "suite file")
        unknown = sorted(set(data) - {"table1", "fig3", "figs45", "stage2", "paper"})
        if unknown:
            raise ConfigError(f"suite file {path}: unknown sections {unknown}; known: table1, fig3, figs45, stage2, paper")
        grid = Grid.from_dict(data.get("table1", {}), f"{path} [table1]")
        grid.name = "table1"  # its over-seeds tables: <runs>/seeds-table1-<scenario>.md
        suite = cls(grid, paper=data.get("paper", {}))
        for section, prefix in (("fig3", "fig3_"), ("figs45", "figs45_"), ("stage2", "stage2_")):
            for key, value in data.get(section, {}).items():
                if not hasattr(suite, prefix + key):
                    raise ConfigError(f"suite file {path}: [{section}] has no key {key!r}")
                setattr(suite, prefix + key, value)
        return suite

    def validate(self) -> "Suite":
        self.table1 = self.table1.validate()
        for m in [*self.fig3_methods, *([self.figs45_method] if self.figs45_variants else [])]:
            if m not in self.table1.methods:
                raise ConfigError(f"fig3/figs45 method {m!r}: not one of [table1] methods {self.table1.methods}")
        for key in ("fig3_seed", "figs45_seed"):
            if getattr(self, key) not in self.table1.seeds:
                raise ConfigError(f"{key} {getattr(self, key)}: not one of [table1] seeds {self.table1.seeds}")
        for method, specs in self.fig3_sources.items():
            if method not in self.fig3_methods:
                raise ConfigError(f"[fig3.sources] {method!r}: not one of [fig3] methods {self.fig3_methods}")
            if not isinstance(specs, list) or not all(isinstance(x, str) for x in specs):
                raise ConfigError(f"[fig3.sources] {method}: give a list of source specs, e.g. "
                                  "[\"recog:checkpoints/recog-{scenario}-s{seed}-full/best.pt\"]")
        if self.fig3_episodes < 1 or self.figs45_episodes < 1:
            raise ConfigError("fig3.episodes and figs45.episodes must be >= 1")
        other = self.stage2_other_seeds_updates
        if self.stage2_samples < 1 or self.stage2_updates < 1 or (other is not None and other < 1):
            raise ConfigError("stage2.samples, stage2.updates and stage2.other_seeds_updates must be >= 1")
        from ..config import RecognitionTrainConfig, apply_overrides

        try:  # a typo fails here, not at the first train-recog after a day of Table I
            apply_overrides(RecognitionTrainConfig(), list(self.stage2_set)).validate()
        except ConfigError as exc:
            raise ConfigError(f"[stage2] set {self.stage2_set}: {exc}") from None
        return self

    def with_networks(self, runs: Path, train: bool, checkpoints: Path | None = None) -> "Suite":
        """The suite with its recognition networks where this run of it finds them: with `train`, under `runs`
        (stage 2 retrained on the decision runs trained there: runs/recog-<scenario>-s<seed>-<variant>/best.pt);
        without, there too where every scenario and seed that needs one (`stage2_seeds`) has a finished one
        trained on the data of the checkpoint this pass evaluates (the runs folder of an earlier `--train`),
        else the [figs45] paths (the committed networks). Table I's sources that name a variant's network
        follow it."""
        from ..config import RECOGNITION_VARIANTS as VARIANTS

        moved = {}
        for label, template in self.figs45_variants.items():
            if train and label not in VARIANTS:
                raise ConfigError(f"[figs45.variants] {label!r}: with train, each label is the variant to train "
                                  f"(one of {list(VARIANTS)})")
            trained = str(runs / f"recog-{{scenario}}-s{'{seed}' if '{seed}' in template else self.figs45_seed}-{label}"
                          / "best.pt")
            if train or all(_serves(Path(trained.format(scenario=Path(sc).name, seed=seed)),
                                    best_checkpoint(_run(self, sc, self.figs45_method, seed), runs, checkpoints))
                            for sc in self.table1.scenarios for seed in self.stage2_seeds(label)):
                moved[template] = trained
        if not moved:
            return self
        def follow(table: dict[str, list[str]]) -> dict[str, list[str]]:
            return {m: [f"{s.partition(':')[0]}:{moved[s.partition(':')[2]]}" if s.partition(':')[2] in moved else s
                        for s in specs] for m, specs in table.items()}

        return dataclasses.replace(self, table1=dataclasses.replace(self.table1, sources=follow(self.table1.sources)),
                                   fig3_sources=follow(self.fig3_sources),
                                   figs45_variants={k: moved.get(v, v) for k, v in self.figs45_variants.items()})

    def stage2_budget(self, seed: int) -> int:
        """With `train`: the updates of the recognition networks trained on this decision seed's data."""
        if seed == self.figs45_seed or self.stage2_other_seeds_updates is None:
            return self.stage2_updates
        return self.stage2_other_seeds_updates

    def stage2_seeds(self, label: str) -> list[int]:
        """The training seeds of the [figs45] method whose decision runs need the network of variant `label`:
        the [figs45] seed (the figures), and every Table I seed when a Table I source of that method names
        the variant's path with {seed} (one network per policy)."""
        template = self.figs45_variants[label]
        per_seed = "{seed}" in template and any(spec.partition(":")[2] == template
                                                for spec in self.table1.sources.get(self.figs45_method, []))
        return sorted({self.figs45_seed, *(self.table1.seeds if per_seed else [])})

    def trained_sources(self, runs: Path) -> set[str]:
        """Table I's sources (templates) that name a network stage 2 trains under `runs`."""
        prefix = str(runs / "recog-{scenario}-")
        return {s for specs in self.table1.sources.values() for s in specs if s.partition(":")[2].startswith(prefix)}

    def quick(self, train: bool) -> "Suite":
        """The smoke version: the first scenario and seed, tiny evaluations (and trainings)."""
        g = self.table1
        grid = dataclasses.replace(g, scenarios=g.scenarios[:1], seeds=g.seeds[:1], episodes=4, recipes=dict(g.recipes),
                                   sources=dict(g.sources))
        if train:
            grid.recipes = {"quick": [*next(iter(g.recipes.values())), *QUICK_SET]}
            grid.steps = 300
        return dataclasses.replace(self, table1=grid, fig3_seed=grid.seeds[0], fig3_episodes=2, fig3_values=[0.0, 0.5, 1.0],
                                   figs45_seed=grid.seeds[0], figs45_agents=[8, 20], figs45_episodes=2,
                                   stage2_samples=3_000, stage2_updates=40, stage2_other_seeds_updates=None,
                                   stage2_set=["eval_every=20"])


def _run(suite: Suite, scenario: str, method: str, seed: int) -> Run:
    return Run(scenario, method, seed, next(iter(suite.table1.recipes)), suite.table1)


def best_checkpoint(run: Run, runs: Path, checkpoints: Path | None) -> Path | None:
    """Where a run's best.pt is: its folder under `runs` (trained here) once its training is finished, else the
    committed run. A run still training or stopped part-way has a best.pt too, but a provisional one: no
    figure is drawn from it (`unfinished_note` says why)."""
    from .keep import unfinished

    here = runs / run.name
    if (here / "best.pt").exists() and unfinished(here) is None:
        return here / "best.pt"
    if checkpoints is not None and (checkpoints / run.name / "best.pt").exists():
        return checkpoints / run.name / "best.pt"
    return None


def _provisional(run: Run, runs: Path) -> str | None:
    """Why the run folder of `run` under `runs` holds only a provisional best.pt (None: none there, or finished)."""
    from .keep import unfinished

    here = runs / run.name
    why = unfinished(here) if (here / "best.pt").exists() else None
    return f"{run.name} is not finished ({why}; its best.pt is provisional)" if why else None


def unfinished_note(run: Run, runs: Path) -> str:
    """Why `run` has nothing to draw: not trained, or its folder under `runs` not finished yet."""
    why = _provisional(run, runs)
    return f"{why}, not drawn yet" if why else f"no {run.name} to draw"


def fallback_note(run: Run, runs: Path, ckpt: Path | None) -> str | None:
    """A note when `ckpt` (best_checkpoint's answer) is the committed run while `runs` holds one of that name
    still training: the figure then is not of the run the tables will be of."""
    why = None if ckpt is None or ckpt.parent == runs / run.name else _provisional(run, runs)
    return f"{run.name} drawn from the committed {ckpt.parent}: {why}" if why else None


def cli_task(main: Callable[[list[str]], int], argv: list[str], cwd: str) -> None:
    """Pool task: one `sumo-svo ...` command in this worker (exit 130: stopped with its state saved)."""
    rc = _cli(main, argv, cwd)
    if rc == STOPPED:
        raise TaskStopped(f"sumo-svo {argv[0]} stopped with its state saved (exit 130); the same command resumes it")
    if rc != 0:
        raise RuntimeError(f"sumo-svo {argv[0]} exited with status {rc}")


def _serves(network: Path, decision: Path | None) -> bool:
    """Whether `network` is a finished recognition run trained on data of the checkpoint `decision`."""
    from ..checkpoint import sha256
    from .keep import read_json, unfinished

    if decision is None or not network.is_file() or unfinished(network.parent) is not None:
        return False
    return (read_json(network.with_suffix(".json")).get("decision") or {}).get("sha256") == sha256(decision)


def kept_networks(prefix: str | Path, decision: str | Path, variants: list[str]) -> tuple[list[str], list[str]]:
    """The variants whose network kept at `prefix`-VARIANT/best.pt serves the checkpoint `decision` (a finished
    recognition run trained on its data: `make recog` trains those no more), and a note for each one kept there
    that does not (another policy's, or unfinished: trained again under runs/)."""
    kept, notes = [], []
    for v in variants:
        network = Path(f"{prefix}-{v}") / "best.pt"
        if not network.is_file():
            continue
        if Path(decision).is_file() and _serves(network, Path(decision)):
            kept.append(v)
        else:
            notes.append(f"{network} is not a finished network trained on the data of {decision}: {v} is trained anew")
    return kept, notes


@dataclass
class Stage2:
    """Where stage 2 of one scenario and decision seed stands under `runs` (with `train`): its decision run,
    the dataset collected from it, each variant's network."""

    scenario: str
    seed: int
    decision: Path
    data: Path
    networks: dict[str, Path]
    blocked: str | None = None
    """Why nothing can start: the decision run is not finished, or the folders hold another policy's data."""
    data_done: bool = False
    networks_left: list[str] = field(default_factory=list)
    """The variants still to train (not finished)."""
    progress: dict[str, str] = field(default_factory=dict)
    """label ('dataset' or a variant) -> how far it is, in words."""

    @property
    def label(self) -> str:
        return f"{self.scenario} s{self.seed}"

    @classmethod
    def all(cls, suite: Suite, runs: Path) -> list["Stage2"]:
        """Every scenario's, for each seed that needs a network (`Suite.stage2_seeds`), the [figs45] seed first."""
        seeds = {label: suite.stage2_seeds(label) for label in suite.figs45_variants}
        order = sorted({s for v in seeds.values() for s in v}, key=lambda s: (s != suite.figs45_seed, s))
        return [cls.of(suite, scenario, runs, seed, [label for label in suite.figs45_variants if seed in seeds[label]])
                for scenario in suite.table1.scenarios for seed in order]

    @classmethod
    def of(cls, suite: Suite, scenario: str, runs: Path, seed: int | None = None,
           labels: list[str] | None = None) -> "Stage2":
        from ..checkpoint import sha256
        from .keep import read_json, unfinished

        name = Path(scenario).name
        seed = suite.figs45_seed if seed is None else seed
        run = _run(suite, scenario, suite.figs45_method, seed)
        prefix = f"recog-{name}-s{seed}-"
        st = cls(name, seed, runs / run.name / "best.pt", runs / f"{prefix}data",
                 {label: runs / f"{prefix}{label}" for label in (suite.figs45_variants if labels is None else labels)})
        why = unfinished(st.decision.parent) if (st.decision.parent / "config.json").exists() else "not trained"
        if why is not None:
            st.blocked = f"its decision run {_rel(st.decision.parent)} is {why} (see {_rel(runs / (run.name + '.log'))})"
            return st
        sha = sha256(st.decision)
        settings, manifest = read_json(st.data / "settings.json"), read_json(st.data / "manifest.json")
        recorded = (settings.get("decision") or {}).get("sha256")
        if recorded is not None and recorded != sha:
            st.blocked = (f"{_rel(st.data)} was collected from another {_rel(st.decision)} ({recorded[:12]}, now {sha[:12]}): "
                          f"delete {_rel(runs / prefix)}* to collect from this one")
            return st
        st.data_done = bool(manifest.get("complete")) and manifest.get("samples") == suite.stage2_samples  # collect's own rule (_complete)
        shards = len(list(st.data.glob("shard-*.npz")))
        st.progress["dataset"] = ("complete" if st.data_done else f"{shards} shard(s)" if shards else "not started")
        for label, folder in st.networks.items():
            trained_on = (read_json(folder / "best.json").get("decision") or {}).get("sha256")
            if trained_on is not None and trained_on != sha:
                st.blocked = (f"{_rel(folder)} was trained on another policy's data: delete "
                              f"{_rel(runs / prefix)}* to train stage 2 on {_rel(st.decision)}")
                return st
            left = unfinished(folder) if (folder / "best.json").exists() else "not started"
            if left is not None:
                st.networks_left.append(label)
            st.progress[label] = left or "finished"
        return st


def stage2_tasks(suite: Suite, commands: Commands, out: Path, runs: Path) -> tuple[list[Task], dict[str, list[Task]], list[str]]:
    """Phase 1b, with `train`: stage 2 on the decision runs trained under `runs` (`Stage2.all`): each one's
    dataset (`collect`, into runs/recog-<scenario>-s<seed>-data), then each variant's network (`train-recog`,
    into runs/recog-<scenario>-s<seed>-<variant>, where `Suite.with_networks` points the suite), both
    resumable; what is finished is not started again. Returns the first tasks, the trainings that follow each
    collection, and the stage 2 units that cannot start (each a note; the caller counts them as failures)."""
    cwd, tasks, follow_ups, blocked = os.getcwd(), [], {}, []
    logs = out.resolve() / "logs"
    for st in Stage2.all(suite, runs):
        if st.blocked:
            blocked.append(f"stage 2, {st.label}: not run: {st.blocked}")
            continue
        trainings = []
        for label in st.networks_left:
            argv = ["train-recog", "--data", str(st.data), "--variant", label, "--updates", str(suite.stage2_budget(st.seed)),
                    "--seed", str(suite.stage2_seed), "--out", str(st.networks[label]), "--resume", "--quiet",
                    *[x for s in suite.stage2_set for x in ("--set", s)]]
            trainings.append(Task(f"stage2 {st.label} {label}", cli_task, (commands.main, argv, cwd),
                                  log=str(logs / f"stage2-{st.scenario}-s{st.seed}-{label}.log")))
        if st.data_done:
            tasks += trainings
            continue
        # the checkpoint carries its environment (layout, horizon, ...); collect varies the agent count itself;
        # the path relative to the checkout, as the dataset's settings record it (a moved checkout still resumes)
        scenario = next(sc for sc in suite.table1.scenarios if Path(sc).name == st.scenario)
        argv = ["collect", "--checkpoint", _rel(st.decision), "--scenario", scenario, "--samples", str(suite.stage2_samples),
                "--workers", "1", "--out", str(st.data), "--quiet"]
        collect = Task(f"stage2 {st.label} dataset", cli_task, (commands.main, argv, cwd),
                       log=str(logs / f"stage2-{st.scenario}-s{st.seed}.log"))
        tasks.append(collect)
        follow_ups[collect.name] = trainings
    return tasks, follow_ups, blocked


def _run_tasks(pool: Pool, tasks: list[Task], notes: list[str],
               follow_ups: dict[str, list[Task]] | None = None) -> tuple[bool, int]:
    """Run `tasks` (and the follow-ups of each that succeeds) on `pool`, a note for each failure; returns
    (whether none stopped on request, how many failed)."""
    stopped, failed = False, 0
    for outcome in pool.run(tasks, (lambda o: follow_ups.get(o.task.name, [])) if follow_ups else None):
        if outcome.status == "stopped":
            _say(f"{outcome.task.name}: stopped; the same command resumes it")
            stopped = True
            continue
        _say(f"{outcome.task.name}: {'done' if outcome.ok else 'FAILED, see ' + str(outcome.task.log)}")
        if not outcome.ok:
            failed += 1
            notes.append(f"{outcome.task.name}: failed ({outcome.error.strip().splitlines()[-1] if outcome.error.strip() else 'no message'})")
    return not stopped, failed


def source_row(method: str, source: str) -> str:
    """The label of a method's checkpoint under another neighbour-SVO source (Table I's rows, Fig. 3's
    curves): TrueSVO with a recognition network is Recog."""
    from ..voi import slug

    label = LABELS.get(method, method)
    if source.startswith("recog"):
        return "Recog" if method == "truesvo" else f"{label}, neighbours {slug(source)}"
    return f"{label}, neighbours {source}"


def fig3_curves(suite: Suite, scenario: str) -> list[tuple[str, str, Run, str | None]]:
    """Fig. 3's curves on a scenario: (label, folder under fig3/, the run whose checkpoint plays, neighbour
    source or None for the method's own), each [fig3] method's own curve first, then its [fig3.sources]."""
    from ..voi import slug

    name, curves = Path(scenario).name, []
    for method in suite.fig3_methods:
        run = _run(suite, scenario, method, suite.fig3_seed)
        label = LABELS.get(method, method)
        curves.append((label, run.name, run, None))
        for template in suite.fig3_sources.get(method, []):
            src = template.format(scenario=name, seed=suite.fig3_seed)
            curves.append((source_row(method, src), f"{run.name}-{slug(src)}", run, src))
    return curves


def figure_tasks(suite: Suite, commands: Commands, out: Path, runs: Path, checkpoints: Path | None,
                 train: bool = False, results: Path | None = None) -> tuple[list[Task], list[str]]:
    """Phase 2: the shared-SVO evaluations (Fig. 3) and the recognition curves (Figs. 4-5); notes on what
    could not run. `results`: kept evaluations (docs/results: fig3/<run>/, figs45/) each command takes where
    they hold exactly its evaluation (`--reuse-from`)."""
    cwd, tasks, notes = os.getcwd(), [], []
    remedy = _remedy(out, train)
    for scenario in suite.table1.scenarios:
        name = Path(scenario).name
        for label, folder, run, source in fig3_curves(suite, scenario):
            ckpt = best_checkpoint(run, runs, checkpoints)
            if ckpt is None:
                if source is None:
                    notes.append(f"Fig. 3, {name}: {unfinished_note(run, runs)}")
                continue  # a source's curve plays the same run: one note
            if source is None and (fallback := fallback_note(run, runs, ckpt)) is not None:
                notes.append(f"Fig. 3, {name}: {fallback}")
            if source is not None and missing_networks([source]):
                path = source.partition(":")[2]
                notes.append(f"Fig. 3, {name}: {label}'s curve: its network {path} does not exist yet: "
                             + remedy(name, suite.fig3_seed, None if run.method == "truesvo" else _rel(ckpt),
                                      _variants_named(suite, path, name, suite.fig3_seed)))
                continue
            argv = ["shared-svo", "--checkpoint", str(ckpt), "--out", str(out / "fig3" / folder), "--episodes",
                    str(suite.fig3_episodes), "--seed", str(suite.table1.eval_seed), "--reuse", "--quiet",
                    "--values", *[f"{v:g}" for v in suite.fig3_values], *(["--neighbour-svo", source] if source else [])]
            if results is not None and (results / "fig3" / folder).is_dir():
                argv += ["--reuse-from", str((results / "fig3" / folder).resolve())]
            tasks.append(Task(f"fig3 {folder}", cli_task, (commands.main, argv, cwd), log=str(out / "logs" / f"fig3-{folder}.log")))
        run = _run(suite, scenario, suite.figs45_method, suite.figs45_seed)
        ckpt = best_checkpoint(run, runs, checkpoints)
        variants = {label: path.format(scenario=name, seed=suite.figs45_seed) for label, path in suite.figs45_variants.items()}
        missing = [p for p in variants.values() if not Path(p).exists()]
        missing_labels = [label for label, p in variants.items() if p in missing]
        if not variants:
            notes.append(f"Figs. 4-5, {name}: not made (no [figs45] variants, or its method {suite.figs45_method} "
                         "left out of --methods)")
            continue
        if ckpt is None or missing:
            notes.append(f"Figs. 4-5, {name}: " + (unfinished_note(run, runs) if ckpt is None else
                                                    f"recognition networks missing: {missing}; "
                                                    f"{remedy(name, suite.figs45_seed, _rel(ckpt), missing_labels)}"))
            continue
        argv = ["recog-curves", "--decision", str(ckpt), "--recog", *[f"{k}={v}" for k, v in variants.items()],
                "--agents", *[str(a) for a in suite.figs45_agents], "--episodes", str(suite.figs45_episodes),
                "--seed", str(suite.figs45_episode_seed), "--csv", str(out / "figs45" / f"recog-curves-{name}.csv"),
                "--episode-csv", str(out / "figs45" / f"recog-episode-{name}.csv"), "--reuse"]
        if results is not None and (results / "figs45").is_dir():
            argv += ["--reuse-from", str((results / "figs45").resolve())]
        tasks.append(Task(f"figs45 {name}", cli_task, (commands.main, argv, cwd), log=str(out / "logs" / f"figs45-{name}.log")))
    return tasks, notes


def table1_groups(suite: Suite, scenario: str, runs: Path, remedy: Callable[..., str] | None = None
                  ) -> tuple[dict[str, list[str]], list[str]]:
    """{row label: one evaluation CSV per training seed} of Table I for a scenario, and notes on its rows: one
    left out (a seed not evaluated), a Recog row whose network learned another policy's behaviour. `remedy`
    (scenario, seed, decision, variants) -> how to make a missing network (default `recognition_remedy`)."""
    from ..voi import slug

    remedy = remedy or recognition_remedy
    groups, notes = {}, []
    for method in suite.table1.methods:
        label = LABELS.get(method, method)
        seeds = suite.table1.seeds
        per_seed = [run_sources(_run(suite, scenario, method, s)) for s in seeds]  # {seed} differs from seed to seed
        for k, source in enumerate(per_seed[0]):
            sources = [specs[k] for specs in per_seed]
            row = label if k == 0 else source_row(method, source)  # k = 0: the method's own evaluation
            csvs = [runs / _run(suite, scenario, method, s).name / "voi" / f"eval-{slug(src)}.csv" for s, src in zip(seeds, sources)]
            if all(p.exists() for p in csvs):
                groups[row] = [str(p) for p in csvs]
                if source.startswith("recog"):  # every seed's: a network learns the one policy whose data it saw
                    for seed, src, csv in zip(seeds, sources, csvs):
                        note = recognition_provenance(f"{row} (training seed {seed})", Path(src.split(":", 1)[1]),
                                                      csv, Path(scenario).name, seed)
                        if note:
                            notes.append(note)
            else:
                unevaluated = []
                for seed, src, csv in zip(seeds, sources, csvs):
                    if csv.exists():
                        continue
                    if missing_networks([src]):
                        path = src.partition(":")[2]
                        run = _run(suite, scenario, method, seed)
                        # the Makefile's default DECISION is TrueSVO's run of that seed; another method's is named
                        decision = None if method == "truesvo" else _rel(runs / run.name / "best.pt")
                        notes.append(f"{row} (training seed {seed}): its network {path} does not exist yet: "
                                     + remedy(Path(scenario).name, seed, decision,
                                              _variants_named(suite, path, Path(scenario).name, seed)))
                    else:
                        unevaluated.append(seed)
                if unevaluated:
                    notes.append(f"{row}: no evaluation of training seed(s) {unevaluated} (not trained here and not "
                                 "committed at this recipe: `make reproduce TRAIN=1`, or a failed evaluation: see logs/)")
    return groups, notes


def _variants_named(suite: Suite, path: str, scenario: str, seed: int) -> list[str] | None:
    """The [figs45] variants whose network `path` is for this scenario and seed (None: not one of theirs)."""
    found = [label for label, t in suite.figs45_variants.items() if t.format(scenario=scenario, seed=seed) == path]
    return found or None


def recognition_provenance(row: str, network: Path, evaluation: Path, scenario: str, seed: int = 0) -> str | None:
    """A note when the recognition `network` of a Table I row was not trained on data of the decision policy
    that `evaluation` (one training seed's) evaluated: stage 2 is meant to learn the behaviour of the
    stage-1 policy it serves, and a network of another seed's policy does not transfer (docs/RESULTS.md,
    "Recog at the authors' budget, Table I's rows"). None when it was, or when the network's manifest is gone."""
    from ..checkpoint import read_manifest
    from ..errors import CheckpointError
    from ..metrics import read_metadata

    try:
        manifest = read_manifest(network)
    except CheckpointError:
        return None
    recorded = manifest.get("decision") or {}
    variant = (manifest.get("model") or {}).get("variant")
    evaluated = read_metadata(evaluation)
    if recorded.get("sha256") and recorded.get("sha256") == evaluated.get("checkpoint_sha256"):
        return None
    source = recorded.get("path", "an unrecorded policy")
    from ..checkpoint import sha256

    then = Path(recorded["path"]) if recorded.get("path") else None
    now = sha256(then) if then is not None and then.is_file() else None
    if now is not None and now != recorded.get("sha256"):
        source += " as it was then (another file holds that path now)"
    return (f"{row}: its network {network} was trained on data of {source} (SHA-256 {str(recorded.get('sha256'))[:12]}), "
            f"not of the policy it serves here, {evaluated.get('checkpoint', evaluation)} "
            f"({str(evaluated.get('checkpoint_sha256'))[:12]}): "
            + recognition_remedy(scenario, seed, evaluated.get("checkpoint", "that checkpoint"),
                                 [variant] if variant else None))


def _remedy(out: Path, train: bool) -> Callable[..., str]:
    """How to make a missing network in this pass: with `train`, stage 2 is this command's own step."""
    if not train:
        return recognition_remedy
    return lambda scenario, seed, decision, variants=None: (
        f"stage 2 did not finish it: run the same `reproduce --train` again (its logs: "
        f"{_rel(out / 'logs')}/stage2-{scenario}-s{seed}*.log)")


def recognition_remedy(scenario: str, seed: int, decision: str | None, variants: list[str] | None = None) -> str:
    """How to make the network(s) a Table I row or Figs. 4-5 need: stage 2 on the decision checkpoint of that
    training seed (`make recog`'s outputs are runs/recog-<scenario>-s<seed>-<variant>), kept where the
    committed suite looks for them."""
    from ..config import RECOGNITION_VARIANTS

    variants = [v for v in (variants or []) if v in RECOGNITION_VARIANTS] or list(RECOGNITION_VARIANTS)
    only = ""
    if sorted(variants) != sorted(RECOGNITION_VARIANTS):
        only = f" VARIANTS={variants[0]}" if len(variants) == 1 else f' VARIANTS="{" ".join(variants)}"'
    kept = " ".join(f"runs/recog-{scenario}-s{seed}-{v}" for v in variants)
    given = f" DECISION={decision}" if decision else ""  # None: the Makefile's, checkpoints/<scenario>-truesvo-s<seed>/best.pt
    return f"`make recog-{scenario} SEED={seed}{only}{given}`, then `sumo-svo keep {kept}` (into checkpoints/)"


def paper_table(suite: Suite, scenario: str) -> str | None:
    from ..analysis.markdown import markdown_table

    rows = suite.paper.get(Path(scenario).name)
    if not rows:
        return None
    return markdown_table(["method (the paper's simulator, quoted)", *[f"{m} (%)" for m in PAPER_METRICS]],
                          [[label, *[f"{v:.1f}" for v in values]] for label, values in rows.items()])


def fig3_markdown(items: list[str], reference: str | None, resamples: int) -> str:
    """fig3-<scenario>.md: the success table, then the speed table, of the curves `items` (LABEL=FOLDER)."""
    from ..analysis.shared_svo import shared_svo_table

    return "\n\n".join(shared_svo_table(items, metric, reference, resamples) for metric in ("success", "speed"))


def write_outputs(suite: Suite, out: Path, runs: Path, notes: list[str], resamples: int, train: bool = False) -> list[Path]:
    """Phase 3: every table and figure from the CSVs; returns the files written."""
    from ..analysis.recognition import curves_summary, plot_curves, read_curves
    from ..recognition.curves import draw_episode_csv
    from ..analysis.seeds import seeds_table
    from ..analysis.shared_svo import plot_shared_svo
    from ..checkpoint import atomic_write_bytes
    from ..metrics import read_metadata

    written = []

    def put(path: Path, text: str) -> None:
        atomic_write_bytes(path, (text.rstrip() + "\n").encode("utf-8"))
        written.append(path)

    metrics = list(PAPER_METRICS)
    for scenario in suite.table1.scenarios:
        name = Path(scenario).name
        groups, row_notes = table1_groups(suite, scenario, runs, _remedy(out, train))
        parts = [f"# Table I, {name}: {len(suite.table1.seeds)} training seed(s), {suite.table1.episodes} paired episodes per "
                 f"seed from seed {suite.table1.eval_seed}, {suite.table1.agents} agents, random SVOs (copo-fixed: its own "
                 "training normal, redrawn every decision; the same spawns); mean [95 % interval] "
                 "over seeds and episodes; differences with the episodes paired (the seeds too for one checkpoint under two "
                 "sources), each with `t [...]`, the interval from the seed means; a difference is shown only where both "
                 "exclude 0"]
        for reference in ("MACAD", "TrueSVO"):
            if reference in groups:
                parts.append(f"Against {reference}:\n\n" + seeds_table(groups, metrics, reference, resamples))
        if not any(r in groups for r in ("MACAD", "TrueSVO")) and groups:
            parts.append(seeds_table(groups, metrics, None, resamples))
        paper = paper_table(suite, scenario)
        if paper:
            parts.append("The paper's Table I (their simulator; quoted from the paper, not measured here):\n\n" + paper)
        if row_notes:
            parts.append("Notes on the rows (left out, or not what the paper's row is):\n"
                         + "\n".join(f"- {n}" for n in row_notes))
        put(out / f"table1-{name}.md", "\n\n".join(parts))

        items = [f"{label}={out / 'fig3' / folder}" for label, folder, _, _ in fig3_curves(suite, scenario)
                 if (out / "fig3" / folder).is_dir()]
        if items:
            ref = "MACAD" if any(i.startswith("MACAD=") for i in items) else None
            put(out / f"fig3-{name}.md", fig3_markdown(items, ref, resamples))
            plot_shared_svo(items, out / f"fig3-{name}.png", ref)
            written.append(out / f"fig3-{name}.png")
        curves = out / "figs45" / f"recog-curves-{name}.csv"
        if curves.exists():
            other = [v for v, same in (read_metadata(curves).get("recog_same_decision_policy") or {}).items() if not same]
            if other:
                decision = read_metadata(curves).get("decision", "that checkpoint")
                notes.append(f"Figs. 4-5, {name}: the network(s) {other} were trained on data of another decision policy "
                             f"than {decision}, whose episodes they are scored on (recog-curves' metadata): "
                             + recognition_remedy(name, suite.figs45_seed, decision, other))
            df = read_curves(curves)
            put(out / f"figs45-{name}.md", curves_summary(df))
            plot_curves(df, out / f"figs45-{name}.png")
            written.append(out / f"figs45-{name}.png")
        trace = out / "figs45" / f"recog-episode-{name}.csv"
        if trace.exists():  # the paper's Fig. 5: one episode and one agent's error over it
            draw_episode_csv(trace, out / f"figs45-{name}-episode.png")
            written.append(out / f"figs45-{name}-episode.png")
    index = ["# make reproduce: what was regenerated", "",
             f"Every file below is made from the per-episode CSVs under {_rel(runs, out)}/, fig3/ and figs45/ alone.", ""]
    index += [f"- {p.relative_to(out)}" for p in written]
    if notes:
        index += ["", "Not made, or not as the paper made it, and why:", *[f"- {n}" for n in notes]]
    put(out / "README.md", "\n".join(index))
    return written


def reproduce(suite: Suite, commands: Commands, pool: Pool, out: str | Path, checkpoints: str | Path | None = "checkpoints",
              train: bool = False, resamples: int = 10_000, runs: str | Path | None = None,
              results: str | Path | None = None) -> int:
    """Run the suite's phases on `pool` into `out`; returns the exit status: 0 when everything was made, 1
    when a task failed (or stage 2 could not start), else 130 when a stop request ended it early (the same
    command resumes). Table I's run folders are `runs` (default `out`/runs): given the folder of an earlier
    sweep, its trained runs are used and its evaluations reused where they hold exactly Table I's (the same
    checkpoint, episodes and seeds). `results` (docs/results; not with `train`): kept evaluations, which
    every evaluation of the suite takes where they hold exactly it (stage1/<run>/voi/, fig3/<run>/, figs45/),
    checked as its own --reuse checks its output folder."""
    out = Path(out)
    if results is not None:
        results = Path(results)
        if train:
            raise ConfigError("--reuse-results with --train: a retrained run has other checkpoints, so no kept "
                              "evaluation holds it; leave one of the two out")
        if not results.is_dir():
            raise ConfigError(f"--reuse-results {results}: no such folder (the kept evaluations are under docs/results)")
    runs = Path(runs) if runs is not None else out / "runs"
    ckpts = None if (train or checkpoints is None) else Path(checkpoints).resolve()
    suite = suite.with_networks(runs, train, ckpts)
    suite.table1.train = train
    failed = False

    def stopped(where: str) -> int:
        _say(f"reproduce: stopped during {where}; run the same command again to resume")
        return 1 if failed else STOPPED

    _say(f"reproduce: table I ({'training first' if train else 'from ' + str(checkpoints)}) into {runs}")
    grid = suite.table1
    if train:  # the networks stage 2 trains come later: their rows are evaluated in the second pass below
        later = suite.trained_sources(runs)
        grid = dataclasses.replace(grid, sources={m: [x for x in v if x not in later] for m, v in grid.sources.items()})
    status = run_sweep(grid, commands, pool, runs, ckpts if ckpts else out / "no-committed-runs", resamples,
                       results / "stage1" if results is not None else None)
    failed = status == 1
    if status == STOPPED or pool.stop_requested:
        return stopped("Table I")
    notes: list[str] = []
    if train and suite.figs45_variants:  # stage 2 on the decision run just trained, then the Recog rows with it
        tasks, follow_ups, notes = stage2_tasks(suite, commands, out, runs)
        failed = failed or bool(notes)
        finished, n_failed = _run_tasks(pool, tasks, notes, follow_ups)
        failed = failed or n_failed > 0
        if not finished or pool.stop_requested:
            return stopped("stage 2")
        # evaluations only (a training that failed above is not retried for hours here): the Recog rows
        status = run_sweep(dataclasses.replace(suite.table1, train=False), commands, pool, runs,
                           out / "no-committed-runs", resamples)
        failed = failed or status == 1
        if status == STOPPED or pool.stop_requested:
            return stopped("Table I's Recog rows")
    tasks, figure_notes = figure_tasks(suite, commands, out, runs.resolve(), ckpts, train, results)
    notes += figure_notes
    finished, n_failed = _run_tasks(pool, tasks, notes)
    failed = failed or n_failed > 0
    if not finished or pool.stop_requested:
        return stopped("the figures")
    written = write_outputs(suite, out, runs, notes, resamples, train)
    _say(f"reproduce: {len(written)} tables and figures, listed in {out / 'README.md'}")
    return 1 if failed else 0


def print_plan(suite: Suite, out: Path, train: bool, file=None, runs: Path | None = None) -> None:
    file = file or sys.stdout  # at call time (a captured or redirected stdout)
    g = suite.table1
    print(f"table I: {g.methods} x {g.scenarios} x seeds {g.seeds}, {g.episodes} episodes from {g.eval_seed}"
          f"{', trained first' if train else ''} -> {runs if runs is not None else out / 'runs'}", file=file)
    print(f"fig 3: {suite.fig3_methods}, seed {suite.fig3_seed}, values {suite.fig3_values}, {suite.fig3_episodes} episodes",
          file=file)
    print(f"figs 4-5: {suite.figs45_method} seed {suite.figs45_seed}, variants {list(suite.figs45_variants)}, "
          f"agents {suite.figs45_agents}, {suite.figs45_episodes} episodes", file=file)
    if train and suite.figs45_variants:
        per_seed = {label: suite.stage2_seeds(label) for label in suite.figs45_variants}
        print(f"stage 2 (after Table I's trainings): {suite.stage2_samples:,} samples collected from each {suite.figs45_method} "
              f"run that needs a network, in each scenario, then for up to {suite.stage2_updates:,} updates each "
              + (f"({suite.stage2_other_seeds_updates:,} on the seeds but {suite.figs45_seed}) "
                 if suite.stage2_other_seeds_updates not in (None, suite.stage2_updates) else "")
              + ", ".join(f"{label} on seed(s) {seeds}" for label, seeds in per_seed.items())
              + "; Table I's Recog rows and Figs. 4-5 use these networks", file=file)


def print_status(suite: Suite, commands: Commands, out: Path, checkpoints: str | Path | None, train: bool,
                 runs: Path | None = None, file=None) -> None:
    """Where the suite stands, only reading: Table I's runs (experiments/status.py) and what the figures
    still lack (the notes `reproduce` would write)."""
    file = file or sys.stdout
    from .status import grid_status, status_table

    out = Path(out)
    runs = Path(runs) if runs is not None else out / "runs"
    ckpts = None if (train or checkpoints is None) else Path(checkpoints).resolve()
    suite = suite.with_networks(runs, train, ckpts)
    table1 = dataclasses.replace(suite.table1, train=train)
    if train:  # the Recog rows wait for stage 2 (below), as in `reproduce`
        later = suite.trained_sources(runs)
        table1.sources = {m: [x for x in v if x not in later] for m, v in table1.sources.items()}
    print("\nTable I's runs:\n\n" + status_table(grid_status(table1, runs, ckpts or out / "no-committed-runs",
                                                               commands.train_config)), file=file)
    if train and suite.figs45_variants:
        print("\nStage 2 (after Table I's trainings; then the Recog rows):", file=file)
        for st in Stage2.all(suite, runs):
            print(f"- {st.label}: " + (f"waits: {st.blocked}" if st.blocked else
                                       "; ".join(f"{k} {v}" for k, v in st.progress.items())), file=file)
    tasks, notes = figure_tasks(suite, commands, out, runs.resolve(), ckpts, train)
    if train:  # what stage 2 will train is not missing
        notes = [n for n in notes if "recognition networks missing" not in n]
    print(f"\nFigures: {len(tasks)} task(s) ready: " + (", ".join(t.name for t in tasks) or "none"), file=file)
    for note in notes:
        print(f"- {note}", file=file)
