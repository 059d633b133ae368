"""Bird's-eye-view plots of a scene and its predictions (matplotlib, no display needed)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")  # headless: plots go to TensorBoard and PNG files only
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from loki_exp.data import schema  # noqa: E402
from loki_exp.data.batch import Forecast, SceneBatch  # noqa: E402

TYPE_COLOURS = {schema.VEHICLE: "tab:blue", schema.PEDESTRIAN: "tab:orange"}


def plot_scene(batch: SceneBatch, forecast: Forecast, scene: int, title: str | None = None,
               ax: Axes | None = None) -> Figure:
    """One scene of a batch: observed past (solid), ground-truth future (dashed, targets only),
    the K predicted futures (thin, translucent) and the road entrance/exit nodes (grey crosses).
    Drawn into ``ax`` when given (a panel of a larger figure), else into a figure of its own."""
    own = ax is None
    if ax is None:
        fig, ax = plt.subplots(figsize=(6, 6), dpi=80)
    else:
        fig = ax.figure
    agents = (batch.scene == scene).nonzero().flatten().tolist()
    traj = forecast.traj.detach().cpu()
    obs, obs_valid = batch.obs_pos.cpu(), batch.obs_valid.cpu()
    fut, fut_valid = batch.fut_pos.cpu(), batch.fut_valid.cpu()
    for a in agents:
        colour = TYPE_COLOURS.get(int(batch.agent_type[a]), "tab:grey")
        past = obs[a][obs_valid[a]]
        ax.plot(past[:, 0], past[:, 1], "-", color=colour, lw=2)
        ax.plot(past[-1:, 0], past[-1:, 1], "o", color=colour, ms=4)
        for k in range(traj.shape[0]):
            ax.plot(traj[k, a, :, 0], traj[k, a, :, 1], "-", color=colour, lw=0.7, alpha=0.35)
        if bool(batch.is_target[a]):
            gt = fut[a][fut_valid[a]]
            ax.plot(gt[:, 0], gt[:, 1], "--", color="black", lw=1.2)
    roads = batch.road_pos[batch.road_scene == scene].cpu()
    if len(roads):
        ax.plot(roads[:, 0], roads[:, 1], "x", color="grey", ms=8, label="road entrance/exit")
    ax.plot([], [], "-", color=TYPE_COLOURS[schema.VEHICLE], label="vehicle (past, samples)")
    ax.plot([], [], "-", color=TYPE_COLOURS[schema.PEDESTRIAN], label="pedestrian (past, samples)")
    ax.plot([], [], "--", color="black", label="ground truth")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(loc="upper right", fontsize=7)
    ax.set_title(title or f"scene {scene}, N = {traj.shape[0]}")
    if own:
        fig.tight_layout()
    return fig
