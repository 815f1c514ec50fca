"""Top-down pictures of episodes: lanes, junctions, agents coloured by SVO, their trajectories and
SUMO's background vehicles (grey). A GIF (one frame per decision) or a PNG of the last frame.

Drawing only, from arrays and the scenario's map: nothing here imports the environment or runs a policy
(the episode recording is `evaluate.record_episode`), so the environment's `render()` can draw with it.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from . import geometry


def draw_map(ax, scenario) -> None:
    """Lane surfaces (grey), lane centrelines (dashed) and road sidelines (black)."""
    from matplotlib.patches import Polygon

    for node in scenario.net.getNodes():
        shape = np.asarray(node.getShape())
        if node.getType() != "dead_end" and len(shape) >= 3:
            ax.add_patch(Polygon(shape, closed=True, facecolor="0.82", edgecolor="none", zorder=0))
    for lane_id, lane in scenario.lanes.items():
        shape = np.asarray(lane.getShape())
        half = lane.getWidth() / 2
        left, right = geometry.offset_polyline(shape, half), geometry.offset_polyline(shape, -half)
        ax.add_patch(Polygon(np.concatenate([left, right[::-1]]), closed=True, facecolor="0.82", edgecolor="none", zorder=0))
        if not lane_id.startswith(":"):
            ax.plot(shape[:, 0], shape[:, 1], color="white", lw=0.6, ls=(0, (4, 4)), zorder=1)
    for line in scenario.sidelines():
        ax.plot(line[:, 0], line[:, 1], color="black", lw=1.0, zorder=1)


def draw_frame(ax, rec: dict, t: int, vehicle) -> None:
    """Frame `t` of a recording: each agent's track so far and its box while on the road, background boxes.
    `rec`: poses (T, N, 4) [x, y, heading, speed], active (T, N) bool, background: T arrays (M_t, 4),
    svo (N,); `vehicle`: the VehicleConfig (box length and width)."""
    from matplotlib import colormaps
    from matplotlib.patches import Polygon

    cmap = colormaps["coolwarm"]
    poses, active = rec["poses"], rec["active"]
    for i in range(poses.shape[1]):
        alive_until = np.flatnonzero(active[: t + 1, i])
        last = alive_until[-1] if len(alive_until) else 0
        track = poses[: last + 1, i]
        colour = cmap(float(rec["svo"][i]))
        ax.plot(track[:, 0], track[:, 1], color=colour, lw=0.8, alpha=0.7, zorder=2)
        if active[t, i]:
            box = geometry.box_corners(poses[t, i : i + 1, :2], poses[t, i : i + 1, 2], vehicle.length, vehicle.width)[0]
            ax.add_patch(Polygon(box, closed=True, facecolor=colour, edgecolor="black", lw=0.5, zorder=3))
    bg = rec["background"][t]
    if len(bg):
        boxes = geometry.box_corners(bg[:, :2], bg[:, 2], vehicle.length, vehicle.width)
        for box in boxes:
            ax.add_patch(Polygon(box, closed=True, facecolor="0.45", edgecolor="black", lw=0.5, zorder=3))


def render_frame(scenario, vehicle, poses: np.ndarray | None, active: np.ndarray | None, background: np.ndarray | None,
                 svo: np.ndarray | None, width_px: int = 960) -> np.ndarray:
    """One state drawn top-down, off-screen: (H, W, 3) uint8. poses (N, 4), active (N,) bool,
    background (M, 4), svo (N,); poses None (before the first episode): the map alone."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg  # off-screen, whatever pyplot's backend
    from matplotlib.figure import Figure

    xmin, ymin, xmax, ymax = scenario.bounds
    aspect = (ymax - ymin + 8) / (xmax - xmin + 8)
    fig = Figure(figsize=(width_px / 100, max(1.5, width_px / 100 * aspect)), dpi=100)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_axes((0, 0, 1, 1))
    draw_map(ax, scenario)
    if poses is not None and len(poses):
        draw_frame(ax, {"poses": poses[None], "active": active[None], "background": [background], "svo": svo}, 0, vehicle)
    ax.set_xlim(xmin - 4, xmax + 4)
    ax.set_ylim(ymin - 4, ymax + 4)
    ax.set_aspect("equal")
    ax.axis("off")
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()


def frame_title(name: str, rec: dict, t: int, decision_dt: float) -> str:
    """What is known at frame `t`: the time and the outcomes so far (the episode's result only on its last frame)."""
    n = rec["poses"].shape[1]
    text = f"{name}: {n} agents   t = {t * decision_dt:.2f} s   arrived {rec['arrived'][t]}, crashed {rec['crashed'][t]}"
    if t == len(rec["poses"]) - 1:
        s = rec["summary"]
        text += f"   (success {100 * s['success']:.0f} %, crash {100 * s['crash']:.0f} %)"
    return text


def write_episode(rec: dict, scenario, vehicle, decision_dt: float, out: str | Path, fps: int = 8,
                  title: str | None = None) -> Path:
    """Write a recording (`evaluate.record_episode`) as a GIF (out ends with .gif) or a PNG of the final
    frame with all trajectories. `title` replaces the scenario name in each frame's title."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib import animation, colormaps
    from matplotlib.cm import ScalarMappable

    xmin, ymin, xmax, ymax = scenario.bounds
    aspect = (ymax - ymin + 8) / (xmax - xmin + 8)
    fig, ax = plt.subplots(figsize=(12, max(2.5, 12 * aspect) + 0.8))
    fig.colorbar(ScalarMappable(cmap=colormaps["coolwarm"]), ax=ax, label="SVO $\\phi$ (0 selfish, 1 altruistic)", shrink=0.8)

    def frame(t: int):
        ax.clear()
        draw_map(ax, scenario)
        draw_frame(ax, rec, t, vehicle)
        ax.set_xlim(xmin - 4, xmax + 4)
        ax.set_ylim(ymin - 4, ymax + 4)
        ax.set_aspect("equal")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_title(frame_title(title or scenario.name, rec, t, decision_dt))

    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    T = len(rec["poses"])
    if out.suffix.lower() == ".gif":
        anim = animation.FuncAnimation(fig, frame, frames=T, interval=1000 / fps)
        anim.save(str(out), writer=animation.PillowWriter(fps=fps))
    else:
        frame(T - 1)
        fig.savefig(out, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return out


def write_layouts(scenario, vehicle, out: str | Path, layouts: list[str] | None = None) -> Path:
    """One panel per spawn layout of `scenario` (all of them by default, the default layout first): every
    slot drawn as a vehicle box on the map, titled with the layout's name and slot count, the scenario's
    default marked; panels stacked for a wide map, side by side for a tall one. README's pictures."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Polygon

    names = layouts or sorted(scenario.layouts, key=lambda n: (n != scenario.default_layout, n))
    slots = {name: scenario.spawn_slots(name) for name in names}  # an unknown name fails before any drawing
    xmin, ymin, xmax, ymax = scenario.bounds
    wide = (xmax - xmin) > 2 * (ymax - ymin)
    fig, axes = (plt.subplots(len(names), 1, figsize=(11, 1.9 * len(names))) if wide
                 else plt.subplots(1, len(names), figsize=(4.2 * len(names), 4.4)))
    for ax, name in zip(np.atleast_1d(axes), names):
        draw_map(ax, scenario)
        for box in geometry.box_corners(slots[name].xy, slots[name].heading, vehicle.length, vehicle.width):
            ax.add_patch(Polygon(box, closed=True, facecolor="tab:blue", edgecolor="black", lw=0.4, zorder=3))
        tag = " (default)" if name == scenario.default_layout else ""
        ax.set_title(f"{scenario.name}: layout '{name}'{tag}, {slots[name].capacity} slots", fontsize=9)
        ax.set_aspect("equal")
        ax.set_xlim(xmin - 2, xmax + 2)
        ax.set_ylim(ymin - 2, ymax + 2)
        ax.axis("off")
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.stem + ".partial" + out.suffix)  # written whole, then renamed
    try:
        fig.savefig(tmp, dpi=110, format=out.suffix[1:] or matplotlib.rcParams["savefig.format"])
        tmp.replace(out)
    finally:
        plt.close(fig)
        tmp.unlink(missing_ok=True)
    return out


def draw_recog_episode(df, scenario, agent: int, out: str | Path, decision_dt: float = 0.25, chance: float = 0.25) -> None:
    """The paper's Fig. 5 from a traced episode (`df`: the rows of a `recog-curves --episode-csv` CSV, columns
    step, agent, x, y, svo, error, seed): the episode top-down on `scenario`'s map (every agent's track
    coloured by its SVO, `agent` in bold) and beside it that agent's recognition error over time, with the
    `chance` level."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib import colormaps

    cmap = colormaps["coolwarm"]
    fig, (a, b) = plt.subplots(1, 2, figsize=(13, 4), gridspec_kw={"width_ratios": [2.2, 1]})
    draw_map(a, scenario)
    for i, g in df.sort_values("step").groupby("agent"):
        bold = i == agent
        a.plot(g["x"], g["y"], color=cmap(float(g["svo"].iloc[0])), lw=2.5 if bold else 0.8,
               alpha=1.0 if bold else 0.5, zorder=3 if bold else 2)
    a.set_aspect("equal")
    phi = float(df.loc[df["agent"] == agent, "svo"].iloc[0])
    a.set_title(f"{scenario.name}, seed {int(df['seed'].iloc[0])}: agent_{agent} (phi = {phi:.2f}) in bold, colour = SVO")
    g = df[df["agent"] == agent].sort_values("step")
    b.plot(g["step"] * decision_dt, g["error"], color="black")
    b.axhline(chance, color="grey", ls="--", lw=1, label="chance (always 0.5)")
    b.set_xlabel("time [s]")
    b.set_ylabel(f"agent_{agent}: mean |phi_hat - phi|")
    b.legend()
    fig.tight_layout()
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
