"""`sumo-svo` command line: netgen, rollout, render, train, eval, shared-svo, voi, collect, train-recog, recog-curves, table, plot, sweep, reproduce."""
from __future__ import annotations

import argparse
import errno
import json
import sys
from pathlib import Path

from .config import RECOGNITION_VARIANTS, ConfigError, EnvConfig, apply_overrides
from .networks import ScenarioError
from .errors import CheckpointError, OutputDirLockedError, WriteFailedError
from .methods import METHODS
from .sim import SumoError


def parse_svo(text: str) -> str:
    """'random', 'fixed:0.3', '0.3' or 'choice:0,1' -> the EnvConfig.svo string."""
    value = text.split(":", 1)[1] if text.startswith("fixed:") else text
    if value == "random":
        return value
    if value.startswith("choice:"):
        try:
            EnvConfig(svo=value).validate()
        except ConfigError as exc:
            raise argparse.ArgumentTypeError(f"--svo {text!r}: {exc}") from None
        return value
    try:
        phi = float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--svo {text!r}: use 'random' or 'fixed:PHI' with PHI in [0, 1]") from None
    if not 0.0 <= phi <= 1.0:
        raise argparse.ArgumentTypeError(f"--svo {text!r}: PHI must lie in [0, 1]")
    return str(phi)


def check_counts(args: argparse.Namespace) -> None:
    """Refuse counts that would run nothing or make no sense, before anything starts."""
    for name, least in (("episodes", 1), ("samples", 1), ("agents", 0), ("seed", 0), ("background", 0), ("workers", 1)):
        value = getattr(args, name, None)
        if value is not None and value < least:
            extra = " (0 draws 8-20 agents per episode, as in training)" if name == "agents" else ""
            raise ConfigError(f"--{name} {value:g}: need at least {least}{extra}")


ENV_SET_HELP = "override any EnvConfig field, e.g. --set reward.speed=0.1 --set horizon=60"
TRAIN_SET_HELP = ("override any TrainConfig field: environment settings under env., e.g. --set env.reward.speed=0.1 "
                  "--set env.horizon=60 --set sac.lr=1e-4 --set eval_every=5000")


def add_env_args(p: argparse.ArgumentParser, set_help: str = ENV_SET_HELP, from_checkpoint: bool = False) -> None:
    if from_checkpoint:
        p.add_argument("--scenario", help="built-in name (bottleneck, merge) or a scenario folder (default: the one the "
                                          "checkpoint was trained on; another needs --allow-other-scenario)")
        p.add_argument("--allow-other-scenario", action="store_true",
                       help="run the checkpoint on a --scenario it was not trained on (recorded in the CSV metadata)")
    else:
        p.add_argument("--scenario", default="bottleneck", help="built-in name (bottleneck, merge) or a scenario folder")
    p.add_argument("--agents", type=int, default=20, help="agents per episode; 0 draws 8-20 per episode as in training")
    p.add_argument("--svo", type=parse_svo, help="'random' (phi ~ U[0,1] per agent; the default), 'fixed:PHI' (every "
                   "agent), or 'choice:a,b,...' (each agent one of the values); a checkpoint of a method whose SVO is part "
                   "of it (copo-fixed) runs by default under the distribution it was trained with")
    p.add_argument("--background", type=float, default=0.0, help="SUMO background vehicles per hour and route (0 = none)")
    p.add_argument("--gui", action="store_true", help="watch in sumo-gui (through traci; needs a display)")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE", help=set_help)


def checkpoint_scenario(args: argparse.Namespace, command: str) -> dict:
    """Fill --scenario with the checkpoint's training scenario when it is not given; refuse another one
    unless --allow-other-scenario (a policy run off its map fails silently, e.g. 15 % success). Returns
    what the CSV metadata records about the choice."""
    from .checkpoint import trained_scenario

    trained = trained_scenario(Path(args.checkpoint))
    spawn = _default_spawn(args, trained) | _default_control(args) | (_default_svo(args) if command in ("eval", "voi") else {})
    if args.scenario is None:
        if trained is None:
            raise ConfigError(f"sumo-svo {command}: {args.checkpoint} names no training scenario in its manifest or "
                              "a config.json beside it; pass --scenario")
        args.scenario = trained
        return {"trained_scenario": trained, **spawn}
    if trained is None or _same_scenario(args.scenario, trained):
        return {"trained_scenario": trained, **spawn} if trained else {}
    if not args.allow_other_scenario:
        raise ConfigError(f"sumo-svo {command}: {args.checkpoint} was trained on scenario {trained!r}, not "
                          f"{args.scenario!r}: leave out --scenario to run it on {trained!r}, or add "
                          "--allow-other-scenario to run it on another map anyway")
    return {"trained_scenario": trained, "allow_other_scenario": True, **spawn}


SPAWN_FIELDS = ("spawn", "spawn_length", "spawn_spacing")


def _default_spawn(args: argparse.Namespace, trained: str | None) -> dict:
    """Without `--set spawn...=`, a checkpoint runs where it was trained to start: its spawn layout and
    density knobs (configs saved before named layouts: the layout of that time), on its own scenario.
    Returns what the metadata records."""
    from .config import EnvConfig

    if _given_keys(args) & set(SPAWN_FIELDS):
        return {}
    if trained is None or (args.scenario is not None and not _same_scenario(args.scenario, trained)):
        return {}
    env = _saved_env(args.checkpoint)
    saved = EnvConfig.from_saved({k: v for k, v in env.items() if k in ("scenario", *SPAWN_FIELDS)} | {"scenario": trained})
    if not saved.spawn:
        return {}
    fields = {k: getattr(saved, k) for k in SPAWN_FIELDS}
    args.set = [*args.set, *(f"{k}={v}" for k, v in fields.items() if v is not None)]
    return {"trained_spawn": fields}


def _given_keys(args: argparse.Namespace) -> set[str]:
    """The EnvConfig fields the command's `--set` items name (without their `env.` prefix)."""
    return {s.split("=", 1)[0].strip().removeprefix("env.") for s in getattr(args, "set", [])}


def _saved_env(checkpoint: str) -> dict:
    """The environment section of a checkpoint's saved config, as saved ({} when there is none)."""
    from .checkpoint import read_manifest

    config = read_manifest(Path(checkpoint)).get("config") or {}
    env = config.get("env", config) if isinstance(config, dict) else {}
    return env if isinstance(env, dict) else {}


def _default_control(args: argparse.Namespace) -> dict:
    """Without `--set vehicle.control=`, a checkpoint drives the vehicle it was trained to drive (its action
    mapping; configs saved before the option: "pid"). Returns what the metadata records."""
    if "vehicle.control" in _given_keys(args) or not Path(args.checkpoint).with_suffix(".json").exists():
        return {}  # (a missing checkpoint is reported where it is loaded)
    vehicle = _saved_env(args.checkpoint).get("vehicle")
    control = vehicle.get("control", "pid") if isinstance(vehicle, dict) else "pid"
    if control == "pid":
        return {}
    args.set = [*args.set, f"vehicle.control={control}"]
    return {"trained_control": control}


def _default_svo(args: argparse.Namespace) -> dict:
    """Without `--svo` or `--set svo=`/`svo_redraw=`, a checkpoint of a method whose own SVO distribution is part
    of the method (its registry entry sets `svo`: copo-fixed, N(0.8, 0.05) or N(0.5, 0.05) redrawn every
    decision) is evaluated under the distribution it was trained with, as its in-training evaluations were:
    its policy's one SVO input would otherwise be off its training distribution. Every other method runs
    on `--svo`'s default (random). For eval and voi only: collect and recog-curves draw the SVOs the
    recognition data need, shared-svo sets them itself. Returns what the metadata records."""
    from .checkpoint import read_manifest
    from .methods import get_method

    if getattr(args, "svo", None) is not None or _given_keys(args) & {"svo", "svo_redraw"}:
        return {}
    if not Path(args.checkpoint).with_suffix(".json").exists():
        return {}
    manifest = read_manifest(Path(args.checkpoint))
    name = manifest.get("method") or (manifest.get("config") or {}).get("method")
    try:
        method = get_method(name)
    except ConfigError:
        return {}
    declared = {s.split("=", 1)[0] for group in (method.env_settings or {}).values() for s in group}
    if "svo" not in declared:
        return {}
    env = _saved_env(args.checkpoint)
    fields = {"svo": env.get("svo", "random"), "svo_redraw": bool(env.get("svo_redraw", False))}
    args.set = [*args.set, f"svo={fields['svo']}", f"svo_redraw={str(fields['svo_redraw']).lower()}"]
    return {"trained_svo": fields}


def _same_scenario(a: str, b: str) -> bool:
    from .networks import scenario_dir

    try:
        return scenario_dir(a).resolve() == scenario_dir(b).resolve()
    except ScenarioError:  # a folder that moved since training: its name decides
        return Path(str(a)).name == Path(str(b)).name


def env_config(args: argparse.Namespace) -> EnvConfig:
    cfg = EnvConfig(scenario=args.scenario, n_agents=args.agents or None, svo=args.svo or "random",
                    background_rate=args.background, gui=args.gui)
    return apply_overrides(cfg, args.set).validate()


def print_summary(title: str, rows: list[dict]) -> None:
    """Mean +- std over episodes of the headline metrics (percent)."""
    from .evaluate import summarise

    print(title)
    for k, (m, s) in summarise(rows, ("success", "crash", "speed", "arrived")).items():
        print(f"  {k:8s} {m:6.1f} +- {s:4.1f} %")


def cmd_netgen(args: argparse.Namespace) -> int:
    from .networks import NETWORKS_DIR, build_network, builtin_scenarios, scenario_dir, stale_differences

    folders = [scenario_dir(s) for s in args.scenarios] or [NETWORKS_DIR / n for n in builtin_scenarios()]
    status = 0
    for folder in folders:
        if args.check:
            diffs = stale_differences(folder)
            if diffs:
                status = 1
                print(f"{folder.name}: STALE ({len(diffs)} differences), run `sumo-svo netgen {folder.name}`")
                for d in diffs[:10]:
                    print(f"  {d}")
            else:
                print(f"{folder.name}: up to date")
        else:
            print(f"built {build_network(folder)}")
    return status


def cmd_rollout(args: argparse.Namespace) -> int:
    from .env import SVOEnv
    from .evaluate import rollout
    from .policies import make_policy

    cfg = env_config(args)
    env = SVOEnv(cfg)
    try:
        rows = rollout(env, make_policy(args.policy, args.seed), args.policy, args.episodes, args.seed,
                       args.csv, args.agents_csv, progress=not args.quiet)
    finally:
        env.close()
    print_summary(f"{cfg.scenario} / {args.policy}: {args.episodes} episodes, seed {args.seed}", rows)
    if args.csv:
        print(f"per-episode rows: {args.csv}")
    return 0


def cmd_render(args: argparse.Namespace) -> int:
    from .env import SVOEnv
    from .evaluate import record_episode
    from .policies import make_policy
    from .render import write_episode

    cfg = env_config(args)
    if args.fcd:
        cfg.fcd_output = str(Path(args.fcd).resolve())
    env = SVOEnv(cfg)
    try:
        rec = record_episode(env, make_policy(args.policy, args.seed), args.seed)
        write_episode(rec, env.scenario, cfg.vehicle, cfg.decision_dt, args.out)
    finally:
        env.close()
    s = rec["summary"]
    print(f"{cfg.scenario} / {args.policy}: 1 episode, seed {args.seed}, {s['n_agents']} agents, {s['steps']} decisions")
    for k in ("success", "crash", "speed", "arrived"):
        print(f"  {k:8s} {100 * s[k]:6.1f} %")
    print(f"picture: {args.out}" + (f"; SUMO FCD: {args.fcd}" if args.fcd else ""))
    return 0


def train_config(args: argparse.Namespace):
    from .config import ModelConfig, TrainConfig

    cfg = TrainConfig(method=args.method, seed=args.seed)
    cfg.env = EnvConfig(scenario=args.scenario, n_agents=args.agents or None, svo=args.svo or "random",
                        background_rate=args.background, gui=args.gui)
    cfg.model = ModelConfig.preset(args.model)
    if args.steps is not None:
        cfg.total_steps = args.steps
    cfg.device = args.device
    from .methods import get_method, training_env_settings

    # The method's own environment settings (copo-fixed's SVO distribution), then the user's --set.
    return apply_overrides(cfg, [*training_env_settings(get_method(args.method), args.scenario), *args.set]).validate()


def cmd_train(args: argparse.Namespace) -> int:
    from .rl.trainer import Trainer

    cfg = train_config(args)
    out = args.out or f"runs/{cfg.env.scenario}-{cfg.method}-s{cfg.seed}"
    trainer = Trainer(cfg, out, resume=args.resume, force=args.force, progress=not args.quiet)
    print(f"training {cfg.method} on {cfg.env.scenario} for {cfg.total_steps} decisions -> {out}", flush=True)
    summary = trainer.run()
    print(json.dumps(summary))
    return 130 if summary["stopped"] else 0


def set_threads(command: str, threads: int) -> None:
    import torch

    if threads < 0:
        raise ConfigError(f"sumo-svo {command}: --threads {threads}: give a count >= 1, or 0 for torch's default")
    if threads:
        torch.set_num_threads(threads)


def cmd_eval(args: argparse.Namespace) -> int:
    from .checkpoint import read_manifest
    from .env import SVOEnv
    from .evaluate import CheckpointRun, evaluate_checkpoint
    from .recognition import source as _recog  # noqa: F401 (registers recog:PATH and recog-mean:PATH)
    from .svo_sources import check_held_out, parse_source

    set_threads("eval", args.threads)
    source = parse_source(args.neighbour_svo) if args.neighbour_svo else None  # bad specs fail before SUMO starts
    scenario_meta = checkpoint_scenario(args, "eval")
    cfg = env_config(args)
    if source is not None:  # before any CSV is opened
        check_held_out(source, args.seed, args.episodes, cfg.scenario)
    if args.workers > 1 or args.ray_address:
        return eval_on_pool(args, cfg, scenario_meta)
    env = SVOEnv(cfg)
    try:
        [rows] = evaluate_checkpoint(env, args.checkpoint, [CheckpointRun(source, args.csv, args.agents_csv, args.steps_csv)],
                                     args.episodes, args.seed, device=args.device, progress=not args.quiet,
                                     metadata=scenario_meta)
    finally:
        env.close()
    if source is not None and hasattr(source, "episode_metrics"):
        errors = [r["recog_error"] for r in rows if r["recog_error"] == r["recog_error"]]
        print(f"  recognition error (mean |phi_hat - phi|, chance 0.25): {sum(errors) / max(len(errors), 1):.4f}")
    method = read_manifest(Path(args.checkpoint))["config"]["method"]
    print_summary(f"{args.checkpoint} ({method}) on {cfg.scenario}, {args.episodes} episodes at "
                  f"{args.agents or '8-20'} agents, svo {cfg.svo}, neighbour SVOs {rows[0]['neighbour_svo']}:", rows)
    return 0


def eval_on_pool(args: argparse.Namespace, cfg: EnvConfig, scenario_meta: dict) -> int:
    """`eval --workers N` / `--ray-address`: the episodes split over a pool, the same rows as one worker."""
    from .checkpoint import read_manifest, sha256
    from .experiments.episodes import EvaluationFailed, parallel_eval
    from .pool import make_pool

    method = read_manifest(Path(args.checkpoint))["config"]["method"]
    meta = {"checkpoint": str(args.checkpoint), "checkpoint_sha256": sha256(Path(args.checkpoint)), **scenario_meta}
    with make_pool(args.workers, args.ray_address) as pool:
        try:
            rows = parallel_eval(pool, cfg.to_dict(), args.checkpoint, args.neighbour_svo, args.episodes, args.seed,
                                 args.csv, args.agents_csv, args.steps_csv, args.device, args.threads, meta)
        except EvaluationFailed as exc:
            print(f"sumo-svo: error: {exc}", file=sys.stderr)
            return 1
    errors = [r["recog_error"] for r in rows if isinstance(r["recog_error"], float) and r["recog_error"] == r["recog_error"]]
    if errors:
        print(f"  recognition error (mean |phi_hat - phi|, chance 0.25): {sum(errors) / len(errors):.4f}")
    print_summary(f"{args.checkpoint} ({method}) on {cfg.scenario}, {args.episodes} episodes at {args.agents or '8-20'} "
                  f"agents, svo {cfg.svo}, neighbour SVOs {rows[0]['neighbour_svo']}, {args.workers} workers:", rows)
    return 0


def cmd_collect(args: argparse.Namespace) -> int:
    from .recognition.collect import collect

    checkpoint_scenario(args, "collect")
    collect(args.checkpoint, args.scenario, args.samples, args.out, seed=args.seed, workers=args.workers,
            episodes_per_shard=args.episodes_per_shard, stochastic=args.stochastic, env_overrides=args.set,
            progress=not args.quiet, ray_address=args.ray_address)
    return 0


def cmd_train_recog(args: argparse.Namespace) -> int:
    from .config import RecognitionModelConfig, RecognitionTrainConfig
    from .recognition.train import RecognitionTrainer

    cfg = RecognitionTrainConfig(model=RecognitionModelConfig.preset(args.model, args.variant), seed=args.seed)
    if args.updates is not None:
        cfg.updates = args.updates
    cfg = apply_overrides(cfg, args.set).validate()
    trainer = RecognitionTrainer(cfg, args.data, args.out, resume=args.resume, progress=not args.quiet)
    print(f"training the {cfg.model.variant} recognition network on {args.data} for {cfg.updates} updates -> {args.out}", flush=True)
    try:
        print(json.dumps(trainer.run()))
    except KeyboardInterrupt:
        return 130
    return 0


def cmd_voi(args: argparse.Namespace) -> int:
    from .voi import run_voi

    set_threads("voi", args.threads)
    scenario_meta = checkpoint_scenario(args, "voi")
    cfg = env_config(args)
    reuse, reuse_from = reuse_args(args)
    report = run_voi(cfg, args.checkpoint, args.sources, args.episodes, args.seed, args.out, device=args.device,
                     from_csv=args.from_csv, window=args.window, resamples=args.resamples, progress=not args.quiet,
                     reuse=reuse, metadata=scenario_meta, reuse_from=reuse_from)
    print(report)
    return 0


def cmd_shared_svo(args: argparse.Namespace) -> int:
    from .shared_svo import DEFAULT_VALUES, evaluate_shared_svo

    set_threads("shared-svo", args.threads)
    scenario_meta = checkpoint_scenario(args, "shared-svo")
    cfg = env_config(args)
    values = args.values or ([0.0, 0.5, 1.0] if args.quick else list(DEFAULT_VALUES))
    episodes = 10 if args.quick and args.episodes == 200 else args.episodes
    reuse, reuse_from = reuse_args(args)
    paths = evaluate_shared_svo(cfg, args.checkpoint, values, episodes, args.seed, args.out, device=args.device,
                                progress=not args.quiet, reuse=reuse, metadata=scenario_meta, reuse_from=reuse_from,
                                neighbour_svo=args.neighbour_svo)
    from .analysis.shared_svo import shared_svo_table

    print(shared_svo_table([f"{Path(args.checkpoint).parent.name}={args.out}"], resamples=2000))
    print(f"per-episode rows: {', '.join(str(p) for p in paths)}")
    return 0


def cmd_recog_curves(args: argparse.Namespace) -> int:
    """`sumo-svo recog-curves`: the paper's Figs. 4-5 collected (sumo_svo.recognition.curves)."""
    from .recognition.curves import collect_curves, curve_plan, curves_env_config, parse_variants

    set_threads("recog-curves", args.threads)
    recog = parse_variants(args.recog)  # bad input fails before SUMO starts
    agents, episodes = curve_plan(args.agent_counts, args.episodes, args.quick)
    reuse, reuse_from = reuse_args(args)

    scenario_meta = checkpoint_scenario(args, "recog-curves")  # --scenario and the trained spawn layout, as eval
    cfg = curves_env_config(args.checkpoint, args.scenario, args.set, max(agents))
    if args.episode_csv:  # the traced episode is held out too: refused before the curves are collected
        from .recognition.source import RecognitionSource

        episode_seed = args.seed if args.episode_seed is None else args.episode_seed
        RecognitionSource(next(iter(recog.values()))).check_held_out(episode_seed, 1, cfg.scenario)
    df = collect_curves(cfg, args.checkpoint, recog, agents, episodes, args.seed, args.csv, device=args.device,
                        progress=not args.quiet, metadata=scenario_meta, reuse=reuse, reuse_from=reuse_from)
    from .analysis.recognition import curves_summary, plot_curves

    print(curves_summary(df))
    print(f"per-step rows: {args.csv}")
    if args.plot:
        plot_curves(df, args.plot)
        print(f"picture: {args.plot}")
    if args.episode_csv:
        from .recognition.curves import collect_episode_trace

        variant, path = next(iter(recog.items()))
        seed = args.seed if args.episode_seed is None else args.episode_seed
        collect_episode_trace(cfg, args.checkpoint, variant, path, seed,
                              args.episode_csv, device=args.device, metadata=scenario_meta,
                              reuse=reuse, reuse_from=reuse_from)
        print(f"traced episode (seed {seed}, {variant}): {args.episode_csv}")
    return 0


def cmd_table(args: argparse.Namespace) -> int:
    """`sumo-svo table KIND`: a Markdown table from result files alone (sumo_svo.analysis)."""
    from .analysis import recognition, seeds, tables, voi

    kind = args.kind
    if kind == "episodes":
        text = tables.episode_table(args.csv, args.metrics, args.labels)
    elif kind == "seeds":
        text = seeds.seeds_table(args.group, args.metrics, args.reference, args.resamples)
    elif kind == "runs":
        chosen = args.seeds or seeds.seeds_in(args.folder, args.scenario, args.methods[0], args.tag)
        if not chosen:
            raise ConfigError(f"{args.folder}: no run folders {args.scenario}-{args.methods[0]}{args.tag}-s<seed>")
        text = seeds.runner_tables(args.folder, args.scenario, args.methods, chosen, tag=args.tag, episodes=args.episodes,
                                   reference=args.reference, metrics=args.metrics, resamples=args.resamples)
    elif kind == "by-step":
        text = tables.step_table(args.csv, args.metrics, args.labels, args.best_min_speed)
    elif kind == "peak-vs-end":
        text = tables.peak_table(args.csv, args.labels, args.best_min_speed)
    elif kind == "learning":
        text = seeds.learning_table(args.group, args.threshold, args.late_from, args.reference, args.late_until)
    elif kind == "by-svo":
        text = tables.svo_table(args.csv, args.bins)
    elif kind == "by-svo-paired":
        text = tables.paired_svo_table(args.pairs, tuple(args.labels), args.bins, tuple(args.metrics), args.resamples)
    elif kind == "voi":
        text = voi.voi_summary(args.reports)
    elif kind == "shared-svo":
        from .analysis.shared_svo import shared_svo_table

        text = shared_svo_table(args.folders, args.metric, args.reference, args.resamples)
    elif kind == "recog":
        text = recognition.runs_table(args.folders)
    else:  # recog-curves
        text = "\n\n".join(recognition.curves_summary(recognition.read_curves(p)) for p in args.csv)
    print(text)
    if args.out:
        from .checkpoint import atomic_write_bytes

        atomic_write_bytes(Path(args.out), (text + "\n").encode())
    return 0


def cmd_plot(args: argparse.Namespace) -> int:
    """`sumo-svo plot KIND`: a figure from result files alone (sumo_svo.analysis)."""
    if args.kind == "training":
        from .analysis.training import plot_training

        plot_training(args.runs, args.out, args.window)
    elif args.kind == "shared-svo":
        from .analysis.shared_svo import plot_shared_svo

        plot_shared_svo(args.folders, args.out, args.reference)
    elif args.kind == "layouts":
        from .config import EnvConfig
        from .render import write_layouts
        from .scenario import load_scenario

        cfg = EnvConfig(scenario=args.scenario)
        write_layouts(load_scenario(cfg.scenario), cfg.vehicle, args.out, args.layouts)
    elif args.kind == "recog-episode":
        from .recognition.curves import draw_episode_csv

        draw_episode_csv(args.csv, args.out)
    else:  # recog-curves
        from .analysis.recognition import plot_curves, read_curves

        plot_curves(read_curves(args.csv), args.out)
    print(f"wrote {args.out}")
    return 0


def add_analysis_parsers(sub) -> None:
    """`table KIND` and `plot KIND`: each kind its own inputs; they read CSVs and reports, run nothing."""
    # the package's defaults (analysis.tables.DEFAULT_METRICS, analysis.seeds.RUNNER_METRICS; a test keeps them equal),
    # named here so that building the parser imports no pandas
    metrics = ["success", "crash", "collision", "offroad", "arrived", "speed"]
    table = sub.add_parser("table", help="a Markdown table of docs/RESULTS.md from per-episode CSVs and reports (runs nothing)")
    kinds = table.add_subparsers(dest="kind", required=True, metavar="KIND")

    def kind(name: str, help: str, labels: bool = False, metric_list: list[str] | None = None) -> argparse.ArgumentParser:
        p = kinds.add_parser(name, help=help, description=help.replace("%%", "%"))
        if metric_list is not None:
            p.add_argument("--metrics", nargs="+", default=metric_list, help="episode columns to show (percent)")
        if labels:
            p.add_argument("--labels", nargs="+", help="one row label per CSV (default: the CSV's policy or run folder)")
        p.add_argument("--out", help="also write the table to this file")
        p.set_defaults(func=cmd_table)
        return p

    p = kind("episodes", "mean +- std over episodes, one row per per-episode CSV", labels=True, metric_list=metrics)
    p.add_argument("csv", nargs="+")
    p = kind("seeds", "over training seeds: each seed's row, the mean with a 95 %% interval (bootstrap over seeds and "
             "episodes), with --reference each group's difference (episodes paired; seeds paired only for one checkpoint "
             "under two sources) and its t interval on the seed means", metric_list=metrics)
    p.add_argument("--group", action="append", required=True, metavar="LABEL=CSV,CSV,...",
                   help="one evaluation CSV per training seed; repeat per method")
    p.add_argument("--reference", help="the group the others are compared with (paired by episode; by seed too where both are the same checkpoints)")
    p.add_argument("--resamples", type=int, default=10_000, help="bootstrap resamples")
    p = kind("runs", "the over-seeds tables of a folder of runs as `make seeds` lays it out "
             "(<scenario>-<method><tag>-s<seed>/eval-<episodes>.csv, voi/eval-{true,noise}.csv)",
             metric_list=["success", "crash", "speed"])
    p.add_argument("folder", help="e.g. runs or docs/results/seeds")
    p.add_argument("--scenario", required=True)
    p.add_argument("--methods", nargs="+", default=["truesvo", "macad"])
    p.add_argument("--seeds", type=int, nargs="+", help="training seeds (default: those of the first method's folders)")
    p.add_argument("--tag", default="", help="run-name tag of the SVO setting ('' for random, '-choice01' for choice:0,1)")
    p.add_argument("--episodes", type=int, default=200, help="the evaluation eval-<EPISODES>.csv of each run")
    p.add_argument("--reference", help="default: the last of --methods")
    p.add_argument("--resamples", type=int, default=10_000, help="bootstrap resamples")
    p = kind("by-step", "runs' eval.csv: one row per in-training evaluation step", labels=True, metric_list=metrics)
    p.add_argument("csv", nargs="+", metavar="EVAL_CSV")
    p.add_argument("--best-min-speed", type=float, nargs="+", metavar="SPEED",
                   help="mark the evaluation best.pt holds under each speed floor (TrainConfig.best_min_speed)")
    p = kind("peak-vs-end", "late degradation: per run, the evaluation best.pt holds against the last one", labels=True)
    p.add_argument("csv", nargs="+", metavar="EVAL_CSV")
    p.add_argument("--best-min-speed", type=float, default=40.0, metavar="SPEED", help="the best.pt speed floor")
    p = kind("learning", "how fast methods learn: per run, the first in-training evaluation at a success threshold "
             "and the mean success late in training; per method, over its seeds, against a reference")
    p.add_argument("--group", action="append", required=True, metavar="LABEL=EVAL_CSV,EVAL_CSV,...",
                   help="one run's eval.csv per training seed; repeat per method")
    p.add_argument("--threshold", type=float, default=75.0, help="success (%%) to reach (default 75)")
    p.add_argument("--late-from", type=int, default=50_000, help="late training: the evaluations from this many decisions on")
    p.add_argument("--late-until", type=int, help="and up to this many decisions (default: to the end of each run)")
    p.add_argument("--reference", help="the group the others' late success is compared with (Welch's t over the seed means)")
    p = kind("by-svo", "per-agent CSVs (--agents-csv): success, off-road, speed per SVO bin")
    p.add_argument("csv", nargs="+", metavar="AGENTS_CSV")
    p.add_argument("--bins", type=int, default=5, help="equal SVO bins over [0, 1]")
    p = kind("by-svo-paired", "two per-agent CSVs of the same episodes (e.g. a voi folder's agents-true.csv and "
                              "agents-noise.csv): per own-SVO bin, both sides and their paired difference with a 95 %% "
                              "interval (over seeds and episodes with one pair per training seed)")
    p.add_argument("pairs", nargs="+", metavar="A_CSV,B_CSV")
    p.add_argument("--labels", nargs=2, default=["a", "b"], metavar=("A", "B"), help="names of the two sides")
    p.add_argument("--metrics", nargs="+", default=["success", "speed"], help="per-agent columns (percent)")
    p.add_argument("--bins", type=int, default=5, help="equal own-SVO bins over [0, 1]")
    p.add_argument("--resamples", type=int, default=10_000, help="bootstrap resamples")
    p = kind("voi", "value-of-information summary, one row per `sumo-svo voi` report folder")
    p.add_argument("reports", nargs="+", metavar="LABEL=FOLDER")
    p = kind("shared-svo", "success (or --metric) against a shared SVO, one column per `sumo-svo shared-svo` folder")
    p.add_argument("folders", nargs="+", metavar="LABEL=FOLDER")
    p.add_argument("--metric", default="success", help="an episode column (percent)")
    p.add_argument("--reference", help="the label the others are compared with, paired by phi and episode (e.g. MACAD)")
    p.add_argument("--resamples", type=int, default=10_000, help="bootstrap resamples")
    p = kind("recog", "recognition runs from their best.json and train.csv")
    p.add_argument("folders", nargs="+", metavar="RECOG_RUN")
    p = kind("recog-curves", "recognition error per variant and agent count, from `sumo-svo recog-curves` CSVs")
    p.add_argument("csv", nargs="+")

    plot = sub.add_parser("plot", help="a figure of docs/RESULTS.md from CSVs (runs nothing)")
    kinds = plot.add_subparsers(dest="kind", required=True, metavar="KIND")
    p = kinds.add_parser("training", help="training curves (success, speed) of run folders, with their evaluations")
    p.add_argument("runs", nargs="+", metavar="RUN_DIR")
    p.add_argument("--window", type=int, default=50, help="episodes in the rolling mean of training rows")
    p.add_argument("--out", required=True, help="image file (.png, .pdf, ...)")
    p.set_defaults(func=cmd_plot)
    p = kinds.add_parser("shared-svo", help="Fig. 3: success and speed against a shared SVO, one line per folder")
    p.add_argument("folders", nargs="+", metavar="LABEL=FOLDER")
    p.add_argument("--reference", help="the label drawn dashed (MACAD in the paper)")
    p.add_argument("--out", required=True, help="image file (.png, .pdf, ...)")
    p.set_defaults(func=cmd_plot)
    p = kinds.add_parser("layouts", help="a scenario's spawn layouts: every slot as a vehicle box on the map, one panel per layout")
    p.add_argument("--scenario", default="bottleneck", help="built-in name (bottleneck, merge) or a scenario folder")
    p.add_argument("--layouts", nargs="+", metavar="NAME", help="the layouts to draw (default: all, the default one first)")
    p.add_argument("--out", required=True, help="image file (.png, .pdf, ...)")
    p.set_defaults(func=cmd_plot)
    p = kinds.add_parser("recog-curves", help="recognition error against agents and against the decision step")
    p.add_argument("csv", help="a CSV written by `sumo-svo recog-curves`")
    p.add_argument("--out", required=True, help="image file (.png, .pdf, ...)")
    p.set_defaults(func=cmd_plot)
    p = kinds.add_parser("recog-episode", help="the paper's Fig. 5: one traced episode on the map and one agent's "
                                               "recognition error over time")
    p.add_argument("csv", help="a CSV written by `sumo-svo recog-curves --episode-csv`")
    p.add_argument("--out", required=True, help="image file (.png, .pdf, ...)")
    p.set_defaults(func=cmd_plot)


def reuse_args(args: argparse.Namespace) -> tuple[bool, Path | None]:
    """(reuse, reuse_from) of an evaluation command: --reuse-from implies --reuse, and must name a folder."""
    kept = Path(args.reuse_from) if args.reuse_from else None
    if kept is not None and not kept.is_dir():
        raise ConfigError(f"--reuse-from {kept}: no such folder (the kept evaluations are under docs/results)")
    return args.reuse or kept is not None, kept


def add_reuse_from(p: argparse.ArgumentParser) -> None:
    p.add_argument("--reuse-from", metavar="DIR", help="with --reuse (implied): CSVs of the same names in DIR that hold "
                   "exactly this evaluation (checked as in --out: checkpoint SHA-256, config, seeds, count) are copied "
                   "into --out instead of being made again, e.g. the committed ones under docs/results")


def add_torch_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--device", default="cpu")
    p.add_argument("--threads", type=int, default=1,
                   help="torch intra-op threads (default 1: one 20-agent forward gains nothing from more, and several "
                        "evaluations side by side slow down many times over when each spins 2+ threads; 0 = torch's default)")
    p.add_argument("--quiet", action="store_true")


def add_pool_args(p: argparse.ArgumentParser, workers_help: str) -> None:
    p.add_argument("--workers", type=int, default=1, help=workers_help)
    p.add_argument("--ray-address", metavar="auto|HOST:PORT|local",
                   help="run the workers as Ray tasks (pip install -e '.[ray]'): 'auto' or HOST:PORT joins a running "
                        "cluster (`ray start --head`), 'local' starts Ray on this machine; default: local processes")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="sumo-svo", description="Multi-agent driving with social value orientation on SUMO")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("netgen", help="rebuild .net.xml files from their plain-XML sources with netconvert")
    p.add_argument("scenarios", nargs="*", help="scenario names or folders (default: all built-in)")
    p.add_argument("--check", action="store_true", help="only report whether the committed networks match their sources")
    p.set_defaults(func=cmd_netgen)

    p = sub.add_parser("rollout", help="run a scripted policy and write per-episode metrics")
    add_env_args(p)
    p.add_argument("--policy", choices=["random", "idm"], default="idm")
    p.add_argument("--episodes", type=int, default=10)
    p.add_argument("--seed", type=int, default=0, help="episode k uses seed SEED + k")
    p.add_argument("--csv", help="per-episode CSV path")
    p.add_argument("--agents-csv", help="per-agent CSV path (one row per agent and episode)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_rollout)

    p = sub.add_parser("render", help="draw one episode as a GIF or PNG; optionally write SUMO FCD for sumo-gui")
    add_env_args(p)
    p.add_argument("--policy", choices=["random", "idm"], default="idm")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="episode.gif", help="output .gif (animation) or .png (last frame)")
    p.add_argument("--fcd", help="also write SUMO floating-car data to this XML file")
    p.set_defaults(func=cmd_render)

    p = sub.add_parser("train", help="train the decision policy (stage 1) with shared-parameter SAC")
    add_env_args(p, TRAIN_SET_HELP)
    p.set_defaults(agents=0)  # training draws 8-20 agents per episode
    p.add_argument("--method", choices=list(METHODS), default="truesvo",
                   help="; ".join(f"{m.name}: {m.summary}" for m in METHODS.values()))
    p.add_argument("--model", choices=["small", "paper-fast", "paper"], default="small", help="network preset (README, Training)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--steps", type=int, help="budget in decisions (default: TrainConfig.total_steps)")
    p.add_argument("--out", help="run folder (default runs/<scenario>-<method>-s<seed>)")
    p.add_argument("--resume", action="store_true", help="continue the run in --out from its latest checkpoint")
    p.add_argument("--force", action="store_true", help="overwrite a run, or resume despite a changed config")
    p.add_argument("--device", default="cpu", help="cpu, cuda, cuda:N or auto")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_train)

    p = sub.add_parser("eval", help="evaluate a trained policy deterministically; one CSV row per episode")
    add_env_args(p, from_checkpoint=True)
    p.add_argument("--checkpoint", required=True, help="a .pt checkpoint (best.pt, final.pt, ckpt-*.pt)")
    p.add_argument("--episodes", type=int, default=200)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--csv")
    p.add_argument("--agents-csv")
    p.add_argument("--steps-csv", help="with a recog source: one row per episode and step (recognition error, pairs)")
    p.add_argument("--neighbour-svo", metavar="SOURCE",
                   help="what fills the neighbours' SVO inputs: true | constant:X | noise | none | recog:PATH | recog-mean:PATH "
                        "(default: the method's training source; the ego's own slot always follows the method)")
    add_torch_args(p)
    add_pool_args(p, "episodes split over N processes (one SUMO each); the rows do not depend on it")
    p.set_defaults(func=cmd_eval)

    p = sub.add_parser("collect", help="collect the recognition dataset from rollouts of a decision policy (stage 2)")
    p.add_argument("--checkpoint", required=True, help="the decision policy (.pt) that drives, with true SVOs")
    p.add_argument("--scenario", help="default: the one the checkpoint was trained on; another needs --allow-other-scenario")
    p.add_argument("--allow-other-scenario", action="store_true", help="collect on a --scenario the policy was not trained on")
    p.add_argument("--samples", type=int, default=800_000, help="agent-decisions to store (default 800,000, the authors')")
    p.add_argument("--out", required=True, help="dataset folder (shards + manifest.json)")
    p.add_argument("--seed", type=int, default=0, help="episode k is reset with seed SEED + k")
    add_pool_args(p, "parallel processes (one SUMO each); the data do not depend on it")
    p.add_argument("--episodes-per-shard", type=int, default=10)
    p.add_argument("--stochastic", action="store_true", help="sample actions instead of the deterministic policy")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE", help=ENV_SET_HELP)
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_collect)

    p = sub.add_parser("train-recog", help="train a recognition network on a collected dataset (stage 2)")
    p.add_argument("--data", required=True, help="a dataset folder written by `sumo-svo collect`")
    p.add_argument("--variant", choices=list(RECOGNITION_VARIANTS), default="full")
    p.add_argument("--model", choices=["small", "paper"], default="small", help="network preset (tokens 64 or 160)")
    p.add_argument("--updates", type=int, help="budget in updates (default RecognitionTrainConfig.updates)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", required=True)
    p.add_argument("--resume", action="store_true")
    p.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                   help="override a RecognitionTrainConfig field, e.g. --set lr=1e-4 --set eval_every=1000")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_train_recog)

    p = sub.add_parser("voi", help="value of SVO information: paired evaluation of neighbour-SVO sources with bootstrap intervals")
    add_env_args(p, from_checkpoint=True)
    p.add_argument("--checkpoint", required=True)
    p.add_argument("--sources", nargs="+", default=["true", "constant:0.5", "noise", "none"],
                   help="neighbour-SVO sources; the first is the reference the others are compared with")
    p.add_argument("--episodes", type=int, default=200)
    p.add_argument("--seed", type=int, default=0, help="episode k uses seed SEED + k for every source (paired)")
    p.add_argument("--out", required=True, help="folder for eval-<source>.csv, agents-<source>.csv and voi.md")
    p.add_argument("--from-csv", action="store_true", help="only recompute the report from the CSVs in --out")
    p.add_argument("--reuse", action="store_true",
                   help="skip sources whose CSVs in --out already hold this evaluation (same checkpoint, seeds, count)")
    add_reuse_from(p)
    p.add_argument("--window", type=float, default=3.0, help="seconds within which two agents contest a conflict point")
    p.add_argument("--resamples", type=int, default=10_000, help="bootstrap resamples")
    add_torch_args(p)
    p.set_defaults(func=cmd_voi)

    p = sub.add_parser("shared-svo", help="success against a shared SVO (the paper's Fig. 3): every agent given the same "
                                          "phi, for each phi of --values, on the same episode seeds")
    add_env_args(p, from_checkpoint=True)
    p.add_argument("--checkpoint", required=True)
    p.add_argument("--values", type=float, nargs="+", help="the shared SVOs (default 0, 0.1, ..., 1)")
    p.add_argument("--episodes", type=int, default=200, help="episodes per value (default 200)")
    p.add_argument("--quick", action="store_true", help="phi in {0, 0.5, 1} and 10 episodes each (a smoke run)")
    p.add_argument("--seed", type=int, default=0, help="episode k uses seed SEED + k for every value (paired)")
    p.add_argument("--out", required=True, help="folder for eval-svo<phi>.csv and agents-svo<phi>.csv")
    p.add_argument("--neighbour-svo", metavar="SOURCE",
                   help="what fills the neighbours' SVO slots instead of the method's own (e.g. recog:PATH: Recog's "
                        "curve from TrueSVO's checkpoint); give each source its own --out")
    p.add_argument("--reuse", action="store_true", help="skip values whose CSVs in --out already hold this evaluation")
    add_reuse_from(p)
    add_torch_args(p)
    p.set_defaults(func=cmd_shared_svo)

    p = sub.add_parser("recog-curves", help="recognition error against the number of agents and the decision step (the "
                                            "paper's Figs. 4-5): the decision policy drives with true SVOs in its training "
                                            "environment, each recognition network scores the same steps")
    p.add_argument("--decision", dest="checkpoint", required=True, metavar="CKPT", help="the decision policy (.pt) that drives")
    p.add_argument("--recog", nargs="+", required=True, metavar="LABEL=PATH", help="the recognition checkpoints, one per variant")
    p.add_argument("--agents", dest="agent_counts", type=int, nargs="+", metavar="N",
                   help="agent counts (default 8 10 12 14 16 18 20)")
    p.add_argument("--episodes", type=int, help="episodes per agent count (default 200)")
    p.add_argument("--seed", type=int, default=20_000, help="episode k uses seed SEED + k at every count (default 20000)")
    p.add_argument("--csv", required=True, help="one row per variant, agent count, episode and step; written as CSV.partial "
                                                "and renamed when complete (the same command resumes a partial one)")
    p.add_argument("--reuse", action="store_true", help="read, not collect, a --csv (and --episode-csv) that already holds "
                                                        "this collection: the same checkpoints by SHA-256, config, seeds, plan")
    add_reuse_from(p)
    p.add_argument("--plot", help="also draw the two panels to this image file")
    p.add_argument("--episode-csv", help="also trace one episode at the largest agent count with the first --recog network "
                                         "(the paper's Fig. 5 as data: every agent's position, SVO and recognition error "
                                         "per step); `sumo-svo plot recog-episode` draws it")
    p.add_argument("--episode-seed", type=int, help="the traced episode's seed (default: --seed)")
    p.add_argument("--quick", action="store_true", help="agents 8 and 20, 2 episodes each (a smoke run)")
    p.add_argument("--scenario", help="default: the one the checkpoint was trained on; another needs --allow-other-scenario")
    p.add_argument("--allow-other-scenario", action="store_true", help="run on a --scenario the policy was not trained on")
    p.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                   help="override a field of the checkpoint's training environment, e.g. --set horizon=60")
    add_torch_args(p)
    p.set_defaults(func=cmd_recog_curves)
    add_analysis_parsers(sub)
    add_sweep_parser(sub)
    return parser


def add_sweep_parser(sub) -> None:
    p = sub.add_parser("sweep", help="train and evaluate a grid of runs (methods x scenarios x seeds x recipes) on a pool; "
                                     "resumes, reuses committed runs of the same recipe, writes the over-seeds tables")
    p.add_argument("--grid", metavar="FILE.toml", help="the grid (sumo_svo/experiments/grid.py shows the keys); the options "
                                                       "below override its values")
    p.add_argument("--quick", action="store_true",
                   help="tiny budgets: truesvo and macad on the bottleneck, seed 0, 300 decisions, 4 evaluation episodes "
                        "(a few minutes; runs/<name>-quick-s0)")
    p.add_argument("--methods", nargs="+")
    p.add_argument("--scenarios", nargs="+")
    p.add_argument("--seeds", type=int, nargs="+")
    p.add_argument("--steps", type=int, help="training budget in decisions (default 100,000)")
    p.add_argument("--svo", type=parse_svo, help="training and evaluation SVOs: random (default) or choice:a,b,...")
    p.add_argument("--episodes", type=int, help="paired evaluation episodes per run (default 200)")
    p.add_argument("--eval-seed", type=int, help="evaluation episode k uses seed EVAL_SEED + k (default 100000: held out from every training episode)")
    p.add_argument("--agents", type=int, help="agents per evaluation episode (default 20)")
    p.add_argument("--reference", help="the tables' reference method (default: the last method)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="training override added to every recipe (as sumo-svo train --set, e.g. env.reward.speed=0.1)")
    p.add_argument("--jobs", "--workers", dest="workers", type=int, default=2, help="runs at a time (default 2)")
    p.add_argument("--ray-address", metavar="auto|HOST:PORT|local",
                   help="run the tasks on Ray (pip install -e '.[ray]'): 'auto' or HOST:PORT joins a cluster started with "
                        "`ray start --head`, 'local' starts Ray here; default: local processes")
    p.add_argument("--runs", default="runs", help="folder of the run folders and tables")
    p.add_argument("--checkpoints", default="checkpoints", help="committed runs that are used as is when of the same recipe")
    p.add_argument("--resamples", type=int, default=10_000, help="bootstrap resamples of the tables")
    p.add_argument("--reuse-from", metavar="DIR", help="kept evaluations (docs/results/stage1: DIR/<run>/voi/): each "
                   "evaluation takes the CSVs there that hold exactly it (checkpoint SHA-256, config, seeds, count)")
    p.add_argument("--no-train", action="store_true",
                   help="train nothing: evaluate the run folders and committed runs there are, list the others")
    p.add_argument("--dry-run", action="store_true", help="print what would run and stop")
    p.add_argument("--status", action="store_true",
                   help="print where each run stands (finished, training, stopped, not started; its progress, rate, "
                        "time left, evaluation) and stop; only reads, so it is safe beside a running sweep")
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser("reproduce", help="the paper's experiment suite (Table I, Fig. 3, Figs. 4-5) from the committed "
                                         "checkpoints, or trained first, into one folder of CSVs, tables and figures")
    p.add_argument("--suite", default="grids/reproduce.toml", help="the suite file (sumo_svo/experiments/reproduce.py)")
    p.add_argument("--out", help="output folder (default out/reproduce, out/reproduce-quick with --quick)")
    p.add_argument("--quick", action="store_true", help="a smoke run of a few minutes: one scenario and seed, tiny evaluations")
    p.add_argument("--train", action="store_true", help="train every run first (into OUT/runs; committed runs ignored), then stage 2 on the "
                   "TrueSVO runs just trained (each seed's recognition dataset and networks, OUT/runs/recog-*)")
    p.add_argument("--scenarios", nargs="+", help="only these scenarios")
    p.add_argument("--methods", nargs="+", help="only these methods")
    p.add_argument("--checkpoints", default="checkpoints", help="the committed runs evaluated without --train")
    p.add_argument("--runs", help="Table I's run folders (default OUT/runs); the --runs of an earlier sweep reuses "
                                  "its runs and evaluations")
    p.add_argument("--reuse-results", metavar="DIR", help="kept evaluations (docs/results: stage1/<run>/voi/, fig3/<run>/, "
                   "figs45/): every evaluation of the suite takes the CSVs there that hold exactly it (the checkpoint's "
                   "SHA-256, episodes, seeds, config), checked as --reuse checks its own; not with --train")
    p.add_argument("--jobs", "--workers", dest="workers", type=int, default=2, help="tasks at a time (default 2)")
    p.add_argument("--ray-address", metavar="auto|HOST:PORT|local", help="run the tasks on Ray (as sweep)")
    p.add_argument("--resamples", type=int, default=10_000, help="bootstrap resamples of the tables")
    p.add_argument("--dry-run", action="store_true", help="print the plan and stop")
    p.set_defaults(func=cmd_reproduce)

    p = sub.add_parser("keep", help="copy finished run folders into the repository (checkpoints/<name>/, their "
                                    "evaluations into --results/<name>/), where the sweep and the README find them")
    p.add_argument("runs", nargs="+", help="run folders (e.g. runs/stage1/bottleneck-truesvo-s1)")
    p.add_argument("--checkpoints", default="checkpoints", help="where the checkpoints go (default checkpoints)")
    p.add_argument("--results", help="where the evaluations (eval-*.csv, voi/) go, e.g. docs/results/stage1")
    p.add_argument("--force", action="store_true", help="replace kept files that differ from the run's")
    p.add_argument("--unfinished", action="store_true", help="keep a run that is not finished (a decision run without final.pt or short of its budget, a "
                                                               "recognition run short of its budget and not stopped early)")
    p.set_defaults(func=cmd_keep)
    p = sub.add_parser("kept-networks", help="print the recognition variants kept at PREFIX-VARIANT/best.pt that were "
                                             "trained on the data of --decision and finished (`make recog` trains the others)")
    p.add_argument("variants", nargs="+", help="e.g. full wo-map wo-attention")
    p.add_argument("--prefix", required=True, help="e.g. checkpoints/recog-merge-s0")
    p.add_argument("--decision", required=True, help="the decision checkpoint the networks must have learned (best.pt)")
    p.set_defaults(func=cmd_kept_networks)


def cmd_kept_networks(args: argparse.Namespace) -> int:
    from .experiments.reproduce import kept_networks

    kept, notes = kept_networks(args.prefix, args.decision, args.variants)
    for note in notes:
        print(f"sumo-svo kept-networks: {note}", file=sys.stderr)
    print(" ".join(kept))
    return 0


def cmd_keep(args: argparse.Namespace) -> int:
    from .experiments.keep import keep_run

    for folder in args.runs:
        kept = keep_run(folder, args.checkpoints, args.results, force=args.force, allow_unfinished=args.unfinished)
        print(f"{kept.name}: {len(kept.written)} file(s) written, {len(kept.unchanged)} already the same"
              + "".join(f"\n  {p}" for p in kept.written))
    return 0


def cmd_reproduce(args: argparse.Namespace) -> int:
    from .experiments.reproduce import Suite, print_plan, print_status, reproduce
    from .experiments.sweep import Commands
    from .pool import make_pool

    suite = Suite.from_toml(args.suite)
    for key in ("scenarios", "methods"):
        if getattr(args, key):
            setattr(suite.table1, key, getattr(args, key))
    if args.methods:
        suite.fig3_methods = [m for m in suite.fig3_methods if m in args.methods]
        suite.table1.sources = {m: v for m, v in suite.table1.sources.items() if m in args.methods}
        if suite.figs45_method not in args.methods:  # Figs. 4-5 (and stage 2) are not in this part of the suite
            suite.figs45_variants = {}
        if suite.table1.reference not in (None, *args.methods):  # as sweep: the tables fall back to the last method
            print(f"[reproduce] the suite's reference {suite.table1.reference!r} is not among --methods; its sweep "
                  f"tables compare with {args.methods[-1]!r}", file=sys.stderr)
            suite.table1.reference = None
    if args.quick:
        suite = suite.quick(args.train)
        if args.resamples == 10_000:
            args.resamples = 1000
    suite = suite.validate()
    out = Path(args.out or ("out/reproduce-quick" if args.quick else "out/reproduce"))
    runs = Path(args.runs) if args.runs else None
    print_plan(suite, out, args.train, runs=runs)
    if args.dry_run:
        print_status(suite, Commands(main, train_config_of), out, args.checkpoints, args.train, runs)
        return 0
    with make_pool(args.workers, args.ray_address) as pool:
        return reproduce(suite, Commands(main, train_config_of), pool, out, args.checkpoints, args.train, args.resamples,
                         runs=runs, results=args.reuse_results)


def cmd_sweep(args: argparse.Namespace) -> int:
    from .experiments.grid import QUICK_SET, Grid
    from .pool import make_pool
    from .experiments.sweep import Commands, plan, run_sweep

    if args.quick:
        grid = Grid(methods=["truesvo", "macad"], scenarios=["bottleneck"], seeds=[0], recipes={"quick": list(QUICK_SET)},
                    steps=300, episodes=4)
        if args.resamples == 10_000:
            args.resamples = 1000
    else:
        grid = Grid.from_toml(args.grid) if args.grid else Grid()
    for key in ("methods", "scenarios", "seeds", "steps", "svo", "episodes", "eval_seed", "agents", "reference"):
        if getattr(args, key) is not None:
            setattr(grid, key, getattr(args, key))
    if args.methods is not None and args.reference is None and grid.reference not in (None, *grid.methods):
        # --methods left out the grid file's reference: the tables fall back to their default, the last method
        print(f"[sweep] the grid's reference {grid.reference!r} is not among --methods; the tables compare with "
              f"{grid.methods[-1]!r} (give --reference to choose)", file=sys.stderr)
        grid.reference = None
    if args.set:
        grid.recipes = {name: [*sets, *args.set] for name, sets in grid.recipes.items()}
    if args.no_train:
        grid.train = False
    grid = grid.validate()
    commands = Commands(main, train_config_of)
    reuse_from = Path(args.reuse_from) if args.reuse_from else None
    if reuse_from is not None and not reuse_from.is_dir():
        raise ConfigError(f"--reuse-from {reuse_from}: no such folder (the kept evaluations are under docs/results/stage1)")
    if args.status:
        from .experiments.status import grid_status, status_table

        print(status_table(grid_status(grid, Path(args.runs), Path(args.checkpoints), train_config_of)))
        return 0
    if args.dry_run:
        p = plan(grid, commands, Path(args.runs), Path(args.checkpoints), args.workers, args.resamples, reuse_from)
        for task in p.tasks:
            print(f"{task.name}: sumo-svo {' '.join(task.args[1])}")
            for follow in p.follow_ups.get(task.name, []):
                print(f"  then {follow.name}: sumo-svo {' '.join(follow.args[1])}")
        return 0
    with make_pool(args.workers, args.ray_address) as pool:
        return run_sweep(grid, commands, pool, args.runs, args.checkpoints, args.resamples, reuse_from)


def train_config_of(argv: list[str]):
    """The TrainConfig `sumo-svo train ARGV...` trains (argv without the leading "train")."""
    return train_config(build_parser().parse_args(argv))


_IO_ERRNOS = {errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EACCES, errno.EPERM, errno.ENOENT, errno.EISDIR,
              errno.ENOTDIR, errno.EFBIG, errno.EIO}


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        check_counts(args)
        return args.func(args)
    except (ConfigError, ScenarioError, SumoError, CheckpointError, OutputDirLockedError, WriteFailedError) as exc:
        print(f"sumo-svo: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # any other failed read or write: one line, the file and the reason
        if exc.errno not in _IO_ERRNOS:
            raise
        where = f" {exc.filename}" if exc.filename else ""
        print(f"sumo-svo: error: cannot access{where}: {exc.strerror or exc}; free space, fix the permissions or "
              "choose another path, then rerun", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
