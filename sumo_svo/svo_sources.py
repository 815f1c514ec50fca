"""What fills the decision policy's SVO inputs: the ego's own slot and its neighbours' slots.

Each vehicle slot of an observation gets the pair `[svo, known]`. The ego's slot (slot 0) is decided by
the method (TrueSVO: its own true SVO; MACAD: `[0, 0]`) and never by a source. A *source* fills the
slots of the learned agents in view (vehicle type AGENT); background vehicles are always `[0, 0]`.

Sources, by their command-line spelling (`sumo-svo eval --neighbour-svo SPEC`):
- `true`        the neighbours' true SVOs (what TrueSVO trains with);
- `constant:X`  X in [0, 1] in every learned-agent slot, known = 1;
- `noise`       a fresh draw per slot and decision from the episode's SVO distribution (U[0, 1]; the listed
                values under `svo="choice:..."`), from a generator seeded by the episode seed, so an
                episode replays exactly (known = 1);
- `none`        `[0, 0]`: the input MACAD sees, "nothing known";
- `recog:PATH`  estimates of a recognition network (stage 2), registered by `sumo_svo.recognition`.

The ego's slot can instead hold a per-agent value an *ego input* gives (`parse_ego`): CoPO's local coordination
factor, `lcf:MU,SIGMA` = phi_i ~ N(MU, SIGMA) clipped to [-1, 1] (the original's range), drawn per agent at the episode start from a
generator seeded by the episode seed (known = 1). A CoPO checkpoint records its learned spec; the policy
then sees that value in place of its own SVO, and the episode's SVOs never.

A source is an object with `reset(seed)` (called at each episode start) and `fill(svo_in, obs, rows,
env)`, which overwrites the neighbour slots of `svo_in (n, V, 2)` for the live agents `rows`. Sources
that run a network on the observation (recog) get the whole batched observation, so one forward serves
every live agent. New kinds register with `register_source(prefix, factory)`.
"""
from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

import numpy as np

from .errors import ConfigError
from .features import AGENT, EGO, SVO_COLUMN

NOISE_STREAM = 0x5F0
"""Mixed into the episode seed for the noise source, so its draws never coincide with the episode's own."""
LCF_STREAM = 0x1CF
"""Mixed into the episode seed for the ego input's draws."""


def true_svo_inputs(obs: dict[str, np.ndarray], ego: bool = True) -> np.ndarray:
    """(..., V, 2) float32 [svo, known]: the true SVO of every learned agent in view (and of the ego when
    `ego`); background vehicles and empty slots [0, 0]."""
    vt = obs["vehicle_type"]
    present = obs["vehicles_mask"].any(-1)
    known = (vt == AGENT) & present
    if ego:
        known = known | ((vt == EGO) & present)
    out = np.zeros(vt.shape + (2,), dtype=np.float32)
    out[..., 0] = np.where(known, obs["vehicles"][..., SVO_COLUMN].max(-1), 0.0)
    out[..., 1] = known
    return out


def neighbour_slots(obs: dict[str, np.ndarray]) -> np.ndarray:
    """(..., V) bool: the slots a source fills (learned agents in view other than the ego)."""
    return (obs["vehicle_type"] == AGENT) & obs["vehicles_mask"].any(-1)


def fill_known(svo_in: np.ndarray, slots: np.ndarray, values) -> None:
    """Write [value, known = 1] into the `slots` (..., V) of svo_in (..., V, 2), in place."""
    svo_in[..., 0] = np.where(slots, values, svo_in[..., 0])
    svo_in[..., 1] = np.where(slots, 1.0, svo_in[..., 1])


class SVOSource(Protocol):
    spec: str

    def reset(self, seed: int | None) -> None: ...

    def fill(self, svo_in: np.ndarray, obs: dict[str, np.ndarray], rows: np.ndarray, env) -> None: ...


class TrueSource:
    """The neighbours' true SVOs."""

    spec = "true"

    def reset(self, seed: int | None) -> None:
        pass

    def fill(self, svo_in: np.ndarray, obs: dict[str, np.ndarray], rows: np.ndarray, env) -> None:
        fill_known(svo_in, neighbour_slots(obs), obs["vehicles"][..., SVO_COLUMN].max(-1))


class ConstantSource:
    """One value X in every learned-agent neighbour slot (known = 1)."""

    def __init__(self, value: float):
        self.value = float(value)
        self.spec = f"constant:{self.value:g}"

    def reset(self, seed: int | None) -> None:
        pass

    def fill(self, svo_in: np.ndarray, obs: dict[str, np.ndarray], rows: np.ndarray, env) -> None:
        fill_known(svo_in, neighbour_slots(obs), self.value)


class NoiseSource:
    """A fresh draw per neighbour slot and decision (known = 1), reproducible from the episode seed: from
    the environment's SVO distribution, U[0, 1] unless its `svo` lists choices (then those values, so the
    control stays inside what the policy was trained on)."""

    spec = "noise"

    def __init__(self):
        self.rng = np.random.default_rng([NOISE_STREAM])

    def reset(self, seed: int | None) -> None:
        self.rng = np.random.default_rng([NOISE_STREAM] if seed is None else [NOISE_STREAM, int(seed)])

    def fill(self, svo_in: np.ndarray, obs: dict[str, np.ndarray], rows: np.ndarray, env) -> None:
        slots = neighbour_slots(obs)
        choices = env.cfg.svo_choices() if env is not None else None
        if choices:
            values = np.asarray(choices)[self.rng.integers(0, len(choices), slots.shape)]
        else:
            values = self.rng.uniform(0.0, 1.0, slots.shape)
        fill_known(svo_in, slots, values.astype(np.float32))


class NoneSource:
    """Nothing known about the neighbours: [0, 0], MACAD's input."""

    spec = "none"

    def reset(self, seed: int | None) -> None:
        pass

    def fill(self, svo_in: np.ndarray, obs: dict[str, np.ndarray], rows: np.ndarray, env) -> None:
        slots = neighbour_slots(obs)
        svo_in[slots] = 0.0


def _constant(arg: str) -> SVOSource:
    try:
        value = float(arg)
    except ValueError:
        value = float("nan")
    if not 0.0 <= value <= 1.0:
        raise ConfigError(f"neighbour SVO source 'constant:{arg}': X must be a number in [0, 1], e.g. constant:0.5")
    return ConstantSource(value)


_FACTORIES: dict[str, tuple[Callable[[str], SVOSource], bool]] = {
    "true": (lambda _: TrueSource(), False),
    "noise": (lambda _: NoiseSource(), False),
    "none": (lambda _: NoneSource(), False),
    "constant": (_constant, True),
}
_FORMS = {"true": "true", "noise": "noise", "none": "none", "constant": "constant:X"}


def register_source(prefix: str, factory: Callable[[str], SVOSource], form: str) -> None:
    """Add a source kind `prefix:ARG` (e.g. recog:PATH); `factory(ARG)` builds it or raises ConfigError."""
    _FACTORIES[prefix] = (factory, True)
    _FORMS[prefix] = form


def accepted_forms() -> list[str]:
    """The source forms registered in this process. The optional ones (recog:PATH) are registered by the
    entry points that offer them (cli, voi, experiments) importing their module; nothing here imports upward."""
    return list(_FORMS.values())


def check_held_out(source: SVOSource, first_seed: int, episodes: int, scenario: str) -> None:
    """A source that learned from episodes (recog:PATH) refuses, before anything runs, evaluation episodes
    (seeds first_seed .. first_seed + episodes - 1 on `scenario`) that it was trained on; the others have
    nothing to check."""
    check = getattr(source, "check_held_out", None)
    if check is not None:
        check(first_seed, episodes, scenario)


def parse_source(spec: str) -> SVOSource:
    """'true' | 'constant:X' | 'noise' | 'none' | 'recog:PATH' (once registered) -> a source, or a ConfigError
    naming the registered forms."""
    prefix, sep, arg = str(spec).partition(":")
    entry = _FACTORIES.get(prefix)
    if entry is None or bool(sep) != entry[1] or (entry[1] and not arg):
        raise ConfigError(f"unknown neighbour SVO source {spec!r}: use one of {', '.join(accepted_forms())}")
    return entry[0](arg)


class LCFInput:
    """The ego input `lcf:MU,SIGMA`: each agent's coordination factor phi_i = clip(MU + SIGMA eps_i, -1, 1),
    eps_i ~ N(0, 1) drawn once per episode (at the first decision after `reset(seed)`) for every agent."""

    def __init__(self, mu: float, sigma: float):
        self.mu, self.sigma = float(mu), float(sigma)
        self.spec = f"lcf:{self.mu:.6g},{self.sigma:.6g}"
        self._rng = np.random.default_rng()
        self._values: np.ndarray | None = None

    def reset(self, seed: int | None) -> None:
        self._rng = np.random.default_rng(None if seed is None else [int(seed), LCF_STREAM])
        self._values = None

    def values(self, n: int) -> np.ndarray:
        """(n,) this episode's phi of agents 0..n-1."""
        if self._values is None or len(self._values) != n:
            self._values = np.clip(self.mu + self.sigma * self._rng.standard_normal(n), -1.0, 1.0)
        return self._values


def parse_ego(spec: str | None) -> LCFInput | None:
    """None | 'lcf:MU,SIGMA' -> the ego input (None: the ego slot follows the method), or a ConfigError."""
    if spec is None:
        return None
    prefix, _, arg = str(spec).partition(":")
    try:
        mu, sigma = (float(x) for x in arg.split(","))
    except ValueError:
        mu = sigma = float("nan")
    if prefix != "lcf" or not (np.isfinite(mu) and np.isfinite(sigma) and sigma >= 0):
        raise ConfigError(f"ego input {spec!r}: use lcf:MU,SIGMA with numbers MU and SIGMA >= 0, e.g. lcf:0.3,0.1")
    return LCFInput(mu, sigma)


def fill_ego(svo_in: np.ndarray, values: np.ndarray) -> None:
    """Write [value, known = 1] into the ego slot (slot 0) of svo_in (n, V, 2) for n values, in place."""
    svo_in[:, 0, 0] = values
    svo_in[:, 0, 1] = 1.0
