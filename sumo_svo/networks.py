"""Scenario folders and their SUMO networks: find them, build `.net.xml` with netconvert, detect a
stale build, and pre-flight a network in a subprocess before libsumo ever loads it.

A scenario folder `<dir>/` holds `<name>.nod.xml`, `<name>.edg.xml`, optionally `<name>.con.xml`
(the plain-XML sources), the built `<name>.net.xml` and `scenario.toml`.
"""
from __future__ import annotations

import functools
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from .errors import ScenarioError  # noqa: F401 (re-exported: callers import it from here)

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

NETWORKS_DIR = Path(__file__).resolve().parent.parent / "networks"
NETCONVERT_OPTIONS = ["--no-turnarounds", "true", "--no-warnings", "true"]


def sumo_tool(name: str) -> str:
    """Path of a SUMO binary (`sumo`, `netconvert`, ...) from the eclipse-sumo wheel, else from PATH."""
    try:
        import sumo

        candidate = Path(sumo.SUMO_HOME) / "bin" / name
        if candidate.exists():
            return str(candidate)
    except ImportError:
        pass
    found = shutil.which(name)
    if found is None:
        raise ScenarioError(f"SUMO tool {name!r} not found: install the eclipse-sumo wheel (pip install eclipse-sumo)")
    return found


def builtin_scenarios() -> list[str]:
    """Names of the scenario folders shipped under networks/."""
    return sorted(p.parent.name for p in NETWORKS_DIR.glob("*/scenario.toml"))


def scenario_dir(scenario: str | os.PathLike) -> Path:
    """Resolve a built-in scenario name or a folder path to the folder holding scenario.toml."""
    path = Path(scenario)
    if path.is_dir():
        if not (path / "scenario.toml").exists():
            raise ScenarioError(f"{path} has no scenario.toml; lay the folder out like networks/bottleneck/")
        return path.resolve()
    if (NETWORKS_DIR / str(scenario) / "scenario.toml").exists():
        return NETWORKS_DIR / str(scenario)
    raise ScenarioError(
        f"unknown scenario {str(scenario)!r}: use one of {', '.join(builtin_scenarios())} "
        "or the path of a folder with scenario.toml and a .net.xml"
    )


def read_scenario_toml(folder: Path) -> dict:
    path = folder / "scenario.toml"
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML ({exc}); fix the file") from None


LEGACY_LAYOUT = "default"
"""The layout name of a scenario.toml written before named layouts (top-level `[[spawn]]` zones)."""


def spawn_layouts(folder: Path, meta: dict | None = None) -> tuple[str, dict[str, list[dict]]]:
    """The named spawn layouts of a scenario folder: (default layout name, {name: zone tables}).

    scenario.toml declares them as `[spawn] default = "NAME"` plus `[[spawn.NAME]]` zones; the older form,
    top-level `[[spawn]]` zones, is read as one layout called "default"."""
    meta = read_scenario_toml(folder) if meta is None else meta
    where = f"{folder / 'scenario.toml'}"
    table = meta.get("spawn")
    if table is None:
        raise ScenarioError(f"{where} declares no spawn layout; add `[spawn] default = \"NAME\"` and `[[spawn.NAME]]` zones")
    if isinstance(table, list):
        return LEGACY_LAYOUT, {LEGACY_LAYOUT: table}
    if not isinstance(table, dict):
        raise ScenarioError(f"{where}: `spawn` must be a table ([spawn]) of named layouts ([[spawn.NAME]])")
    layouts = {k: v for k, v in table.items() if k != "default"}
    for name, zones in layouts.items():
        if not isinstance(zones, list) or not zones or not all(isinstance(z, dict) for z in zones):
            raise ScenarioError(f"{where}: spawn layout {name!r} must be a non-empty array of zone tables ([[spawn.{name}]])")
    if not layouts:
        raise ScenarioError(f"{where}: [spawn] names no layout; add `[[spawn.NAME]]` zones")
    default = table.get("default", next(iter(layouts)))
    if default not in layouts:
        raise ScenarioError(f"{where}: [spawn] default = {default!r} is not a layout; the layouts are {sorted(layouts)}")
    return str(default), layouts


def sources(folder: Path, name: str | None = None) -> dict[str, Path]:
    """The plain-XML sources of a scenario folder, keyed by netconvert option."""
    name = name or read_scenario_toml(folder).get("name", folder.name)
    found = {}
    for option, suffix in (("--node-files", "nod"), ("--edge-files", "edg"), ("--connection-files", "con")):
        path = folder / f"{name}.{suffix}.xml"
        if path.exists():
            found[option] = path
    return found


def build_network(folder: Path, output: Path | None = None) -> Path:
    """Run netconvert on a folder's sources; writes `<name>.net.xml` (or `output`). Returns the output path."""
    meta = read_scenario_toml(folder)
    name = meta.get("name", folder.name)
    src = sources(folder, name)
    if "--node-files" not in src or "--edge-files" not in src:
        raise ScenarioError(f"{folder}: need {name}.nod.xml and {name}.edg.xml to build the network")
    output = Path(output) if output else folder / meta.get("net", f"{name}.net.xml")
    args = [sumo_tool("netconvert")]
    for option, path in src.items():
        args += [option, str(path)]
    args += NETCONVERT_OPTIONS + list(meta.get("netconvert_options", [])) + ["--output-file", str(output)]
    tmp = output.with_name(output.name + ".tmp.xml")
    args[-1] = str(tmp)
    proc = subprocess.run(args, capture_output=True, text=True)
    if proc.returncode != 0 or not tmp.exists():
        tmp.unlink(missing_ok=True)
        raise ScenarioError(f"netconvert failed for {folder} (exit {proc.returncode}):\n{proc.stderr.strip()}")
    os.replace(tmp, output)  # atomic: a failed build never leaves half a network behind
    return output


def network_signature(net_path: Path) -> dict:
    """What a network means for the simulation: lane shapes/widths, connections, junction shapes (via sumolib)."""
    import sumolib

    net = sumolib.net.readNet(str(net_path), withInternal=True)
    lanes = {}
    for edge in net.getEdges(withInternal=True):
        for lane in edge.getLanes():
            lanes[lane.getID()] = (round(lane.getWidth(), 2), tuple((round(x, 2), round(y, 2)) for x, y in lane.getShape()))
    connections = sorted(
        (c.getFromLane().getID(), c.getToLane().getID(), c.getViaLaneID() or "")
        for edge in net.getEdges()
        for conns in edge.getOutgoing().values()
        for c in conns
    )
    junctions = {n.getID(): (n.getType(), tuple((round(x, 2), round(y, 2)) for x, y in n.getShape())) for n in net.getNodes()}
    return {"lanes": lanes, "connections": connections, "junctions": junctions}


def stale_differences(folder: Path) -> list[str]:
    """Rebuild a folder's network into a temp dir and list how the committed .net.xml differs (empty = up to date)."""
    meta = read_scenario_toml(folder)
    committed = folder / meta.get("net", f"{meta.get('name', folder.name)}.net.xml")
    if not committed.exists():
        return [f"{committed} is missing"]
    with tempfile.TemporaryDirectory() as tmp:
        fresh = build_network(folder, Path(tmp) / "fresh.net.xml")
        a, b = network_signature(committed), network_signature(fresh)
    diffs = []
    for key in ("lanes", "junctions"):
        for item in sorted(set(a[key]) | set(b[key])):
            if a[key].get(item) != b[key].get(item):
                diffs.append(f"{key[:-1]} {item}: committed {a[key].get(item)} != sources {b[key].get(item)}")
    if a["connections"] != b["connections"]:
        diffs.append(f"connections differ: committed {a['connections']} != sources {b['connections']}")
    return diffs


@functools.lru_cache(maxsize=64)
def _preflight_cached(path: str, mtime_ns: int, size: int) -> None:
    proc = subprocess.run(
        [sumo_tool("sumo"), "-n", path, "--end", "0", "--no-step-log", "true", "--no-warnings", "true"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    if proc.returncode != 0:
        how = f"killed by signal {-proc.returncode}" if proc.returncode < 0 else f"exit {proc.returncode}"
        if proc.returncode in (-11, 139, 245):
            how += " (SUMO crashed: the file is malformed in a way SUMO does not report)"
        raise ScenarioError(
            f"SUMO cannot load the network {path} ({how}):\n{proc.stderr.strip() or '(no message)'}\n"
            "Rebuild it from its plain-XML sources with `sumo-svo netgen` (or `make networks`)."
        )


def preflight(net_path: Path) -> None:
    """Load a network with the `sumo` binary in a subprocess, so a file that segfaults SUMO cannot kill this process."""
    net_path = Path(net_path)
    if not net_path.exists():
        raise ScenarioError(f"network file {net_path} does not exist; build it with `sumo-svo netgen` (or `make networks`)")
    stat = net_path.stat()
    if stat.st_size == 0:
        raise ScenarioError(f"network file {net_path} is empty; rebuild it with `sumo-svo netgen`")
    _preflight_cached(str(net_path.resolve()), stat.st_mtime_ns, stat.st_size)


def main(argv: list[str] | None = None) -> int:
    """`python -m sumo_svo.networks [folders...]`: rebuild networks (all built-in ones by default)."""
    folders = [scenario_dir(a) for a in (argv if argv is not None else sys.argv[1:])] or [
        NETWORKS_DIR / n for n in builtin_scenarios()
    ]
    for folder in folders:
        print(f"built {build_network(folder)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
