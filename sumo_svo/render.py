"""Top-down pictures of episodes: lanes, junctions, agents coloured by SVO, their trajectories and
SUMO's background vehicles (grey). A GIF (one frame per decision) or a PNG of the last frame."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from . import geometry
from .env import SVOEnv
from .evaluate import run_episode


def record_episode(env: SVOEnv, policy, seed: int) -> dict:
    """Play an episode and keep every frame: agent poses (T+1, N, 4), active (T+1, N), background poses per step."""
    frames = {"poses": [], "active": [], "background": []}

    def keep(e: SVOEnv, result) -> None:
        frames["poses"].append(e.dynamics.poses.copy())
        # On the road in this frame: still active, or stopped by the horizon (not by an event).
        frames["active"].append(e.active | (result.truncated if result is not None else False))
        frames["background"].append(e.background_poses.copy())

    result = run_episode(env, policy, seed, on_step=keep)
    return {"poses": np.stack(frames["poses"]), "active": np.stack(frames["active"]), "background": frames["background"],
            "summary": result.summary, "svo": env.svo.copy()}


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


def draw_frame(ax, scenario, rec: dict, t: int, cfg) -> None:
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
            box = geometry.box_corners(poses[t, i : i + 1, :2], poses[t, i : i + 1, 2], cfg.length, cfg.width)[0]
            ax.add_patch(Polygon(box, closed=True, facecolor=colour, edgecolor="black", lw=0.5, zorder=3))
    bg = rec["background"][t]
    if len(bg):
        boxes = geometry.box_corners(bg[:, :2], bg[:, 2], cfg.length, cfg.width)
        for box in boxes:
            ax.add_patch(Polygon(box, closed=True, facecolor="0.45", edgecolor="black", lw=0.5, zorder=3))


def render_state(env: SVOEnv, width_px: int = 960) -> np.ndarray:
    """The environment as it is now, drawn top-down: (H, W, 3) uint8 (lanes, agents coloured by SVO,
    background vehicles grey)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg  # off-screen, whatever pyplot's backend
    from matplotlib.figure import Figure

    sc = env.scenario
    xmin, ymin, xmax, ymax = sc.bounds
    aspect = (ymax - ymin + 8) / (xmax - xmin + 8)
    fig = Figure(figsize=(width_px / 100, max(1.5, width_px / 100 * aspect)), dpi=100)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_axes((0, 0, 1, 1))
    draw_map(ax, sc)
    if env.n:
        rec = {"poses": env.dynamics.poses[None], "active": env.active[None], "background": [env.background_poses],
               "svo": env.svo}
        draw_frame(ax, sc, rec, 0, env.cfg.vehicle)
    ax.set_xlim(xmin - 4, xmax + 4)
    ax.set_ylim(ymin - 4, ymax + 4)
    ax.set_aspect("equal")
    ax.axis("off")
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()


def render_episode(env: SVOEnv, policy, seed: int, out: str | Path, fps: int = 8, title: str | None = None) -> dict:
    """Write a GIF (out ends with .gif) or a PNG of the final frame with all trajectories. Returns the episode summary."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib import animation, colormaps
    from matplotlib.cm import ScalarMappable

    rec = record_episode(env, policy, seed)
    sc, cfg = env.scenario, env.cfg.vehicle
    xmin, ymin, xmax, ymax = sc.bounds
    aspect = (ymax - ymin + 8) / (xmax - xmin + 8)
    fig, ax = plt.subplots(figsize=(12, max(2.5, 12 * aspect) + 0.8))
    fig.colorbar(ScalarMappable(cmap=colormaps["coolwarm"]), ax=ax, label="SVO $\\phi$ (0 selfish, 1 altruistic)", shrink=0.8)
    s = rec["summary"]
    heading = title or f"{sc.name}: {s['n_agents']} agents, success {100*s['success']:.0f}%, crash {100*s['crash']:.0f}%"

    def frame(t: int):
        ax.clear()
        draw_map(ax, sc)
        draw_frame(ax, sc, rec, t, cfg)
        ax.set_xlim(xmin - 4, xmax + 4)
        ax.set_ylim(ymin - 4, ymax + 4)
        ax.set_aspect("equal")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_title(f"{heading}   t = {t * env.cfg.decision_dt:.2f} s")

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
    return s
