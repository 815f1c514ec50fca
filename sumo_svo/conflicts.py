"""Conflict points of a scenario and who passes them first: the raw data of the yielding measure.

A conflict point is the start of a lane that several routes share after arriving from different lanes
(the neck of the bottleneck, the lanes the ramp merges into). `scenario.toml` names them:

    [[conflict]]
    name = "neck"
    lane = "neck_0"

An agent *passes* a conflict point in the first step its progress along its global path reaches the
start of that lane; only agents whose route holds the lane contest it. `PassTracker` records that step
per agent during an episode (an `on_step` hook of `evaluate.run_episode`). Which of two agents on
different routes that pass within a few seconds of each other went first is the yielding order
(sumo_svo/voi.py).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .networks import ScenarioError


@dataclass(frozen=True)
class Conflict:
    name: str
    lane: str
    offset: np.ndarray  # (R,) arc length of the lane's start along each route [m]; NaN where the route lacks it


def scenario_conflicts(scenario) -> list[Conflict]:
    """The `[[conflict]]` entries of a scenario, checked, with each route's offset of the conflict lane."""
    specs = scenario.meta.get("conflict", [])
    if not isinstance(specs, list) or not all(isinstance(s, dict) for s in specs):
        raise ScenarioError(f"{scenario.folder}/scenario.toml: `conflict` must be an array of tables ([[conflict]])")
    out = []
    for spec in specs:
        name, lane = spec.get("name"), spec.get("lane")
        if not name or not lane:
            raise ScenarioError(f"{scenario.folder}/scenario.toml: every [[conflict]] needs `name` and `lane` ({spec})")
        if lane not in scenario.lanes:
            raise ScenarioError(f"{scenario.folder}/scenario.toml: conflict {name!r}: unknown lane {lane!r}")
        start = np.asarray(scenario.lanes[lane].getShape()[0], dtype=float)
        offset = np.full(len(scenario.routes), np.nan)
        for r, route in enumerate(scenario.routes):
            if lane in route.lanes:
                k = int(np.argmin(np.linalg.norm(route.points - start, axis=1)))
                offset[r] = route.cumlen[k]
        if np.isfinite(offset).sum() < 2:
            raise ScenarioError(f"{scenario.folder}/scenario.toml: conflict {name!r}: lane {lane!r} is on fewer than "
                                "two routes, so nobody contests it")
        out.append(Conflict(str(name), str(lane), offset))
    return out


class PassTracker:
    """First step each agent passes each conflict point; use as `on_step` of `run_episode`."""

    def __init__(self, conflicts: list[Conflict]):
        self.conflicts = conflicts

    def __call__(self, env, result) -> None:
        if result is None:  # after reset
            self.steps = np.full((len(self.conflicts), env.n), -1, dtype=np.int64)
            return
        progress = result.info["progress"]
        for c, conflict in enumerate(self.conflicts):
            at = conflict.offset[env.route_index]
            passed = result.active & np.isfinite(at) & (progress >= np.nan_to_num(at, nan=np.inf)) & (self.steps[c] < 0)
            self.steps[c][passed] = env.t

    def per_agent(self, route_index: np.ndarray) -> tuple[list[str], np.ndarray]:
        """Per agent: the conflict point it contests (the first `[[conflict]]` whose lane its route holds; ''
        if none) and the step it passed it (-1 if it did not)."""
        names, steps = [], np.full(len(route_index), -1, dtype=np.int64)
        for i, r in enumerate(route_index):
            c = next((c for c, conflict in enumerate(self.conflicts) if np.isfinite(conflict.offset[r])), None)
            names.append("" if c is None else self.conflicts[c].name)
            if c is not None:
                steps[i] = self.steps[c, i]
        return names, steps
