"""Shared fixtures: environments that are always closed (libsumo holds one simulation per process)
and a tiny straight-road scenario folder built with netconvert in a temp dir."""
from __future__ import annotations

import shutil
import textwrap
from pathlib import Path

import pytest

from sumo_svo.config import EnvConfig
from sumo_svo.env import SVOEnv
from sumo_svo.networks import build_network

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture
def make_env():
    """make_env(**EnvConfig fields) -> SVOEnv; every env made is closed at teardown."""
    made: list[SVOEnv] = []

    def factory(**fields) -> SVOEnv:
        env = SVOEnv(EnvConfig(**fields))
        made.append(env)
        return env

    yield factory
    for env in made:
        env.close()


def write_straight_scenario(folder: Path, lanes: int = 2, length: float = 60.0, extra_toml: str = "") -> Path:
    """A one-edge road of `lanes` lanes along +x, with one route and one spawn zone per lane."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "straight.nod.xml").write_text(
        f'<nodes><node id="a" x="0" y="0" type="dead_end"/><node id="b" x="{length}" y="0" type="dead_end"/></nodes>\n'
    )
    (folder / "straight.edg.xml").write_text(
        f'<edges><edge id="road" from="a" to="b" numLanes="{lanes}" speed="13.89" width="3.5"/></edges>\n'
    )
    routes = "".join(f'\n[[route]]\nid = "r{i}"\nlanes = ["road_{i}"]\n' for i in range(lanes))
    spawns = "".join(f'\n[[spawn]]\nlane = "road_{i}"\nstart = 5.0\nend = 25.0\nspacing = 10.0\n' for i in range(lanes))
    (folder / "scenario.toml").write_text(textwrap.dedent(f'name = "straight"\nnet = "straight.net.xml"\n') + routes + spawns + extra_toml)
    build_network(folder)
    return folder


@pytest.fixture
def straight_scenario(tmp_path) -> Path:
    return write_straight_scenario(tmp_path / "straight")


@pytest.fixture
def scenario_copy(tmp_path):
    """scenario_copy(name) -> a writable copy of a built-in scenario folder."""
    def copy(name: str) -> Path:
        dst = tmp_path / name
        shutil.copytree(ROOT / "networks" / name, dst)
        return dst

    return copy
