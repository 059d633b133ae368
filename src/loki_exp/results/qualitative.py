"""``python -m loki_exp.results.qualitative RUN_DIR --out results/figures/qualitative.png``: the paper's
qualitative figure for a trained run.

A few test scenes in bird's-eye view (metres): every agent's observed past, the ground-truth future
of the targets and the N = 20 sampled futures (:func:`loki_exp.viz.plot_scene`), and for one focus
agent per scene (circled) its frame-wise ground-truth intention next to the intention the model
predicts for its most likely sample (N = 1, z = 0), over the future horizon in seconds. The run's
own config rebuilds data and model exactly as trained (as ``loki_exp.evaluate`` does) and the best
checkpoint is loaded. Scenes default to those with the most turning / lane-changing targets.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402
from matplotlib.colors import ListedColormap  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402

from loki_exp.cli import STAGES, run_command  # noqa: E402
from loki_exp.data import schema  # noqa: E402
from loki_exp.data.batch import Forecast, SceneBatch, SceneSample  # noqa: E402
from loki_exp.evaluate import load_split  # noqa: E402
from loki_exp.viz import plot_scene  # noqa: E402

TURN, LANE_CHANGE = schema.CATEGORIES.index("turn"), schema.CATEGORIES.index("lane_change")
VOCABULARY = {schema.VEHICLE: schema.VEHICLE_INTENTS, schema.PEDESTRIAN: schema.PEDESTRIAN_INTENTS}


def rare_targets(sample: SceneSample) -> int:
    """Turning or lane-changing targets of a window (what makes a scene worth showing)."""
    return int((sample.is_target & (sample.category[:, TURN] | sample.category[:, LANE_CHANGE])).sum())


def pick_scenes(samples: Sequence[SceneSample], count: int) -> list[int]:
    """The ``count`` windows with the most rare-manoeuvre targets (then most targets), from distinct
    scenarios where possible; ties in split order."""
    order = sorted(range(len(samples)), key=lambda i: (-rare_targets(samples[i]), -int(samples[i].is_target.sum()), i))
    chosen, seen = [], set()
    for i in order:
        if samples[i].scenario not in seen:
            chosen.append(i)
            seen.add(samples[i].scenario)
        if len(chosen) == count:
            return chosen
    return (chosen + [i for i in order if i not in chosen])[:count]


def focus_agent(batch: SceneBatch, scene: int) -> int:
    """The scene's most interesting target: turning, else lane-changing, else a vehicle, else any."""
    agents = ((batch.scene == scene) & batch.is_target).nonzero().flatten().tolist()
    if not agents:
        raise ValueError(f"scene {scene} has no target agent")
    rank = lambda a: (not bool(batch.category[a, TURN]), not bool(batch.category[a, LANE_CHANGE]),
                      int(batch.agent_type[a]) != schema.VEHICLE, a)
    return min(agents, key=rank)


def predicted_intention(forecast: Forecast, agent: int, agent_type: int) -> np.ndarray | None:
    """[T_fut] class index of the first sample's intention head for the agent's type (None: no head)."""
    logits = forecast.vehicle_intent_logits if agent_type == schema.VEHICLE else forecast.pedestrian_intent_logits
    return None if logits is None else logits[0, agent].argmax(-1).cpu().numpy()


def intention_strip(ax: Axes, truth: np.ndarray, predicted: np.ndarray | None, agent_type: int, dt: float) -> None:
    """Two rows of coloured frames over the future horizon: ground truth (GI) and prediction (PI)."""
    names = VOCABULARY[agent_type]
    colours = ListedColormap([plt.get_cmap("tab10")(i) for i in range(len(names))] + [(0.85, 0.85, 0.85, 1.0)])
    unknown = len(names)  # IGNORE_INTENT frames drawn grey
    rows = [np.where(truth < 0, unknown, truth)]
    labels = ["GI"]
    if predicted is not None:
        rows.append(predicted)
        labels.append("PI (N = 1)")
    horizon = len(truth) * dt
    ax.imshow(np.stack(rows), aspect="auto", cmap=colours, vmin=0, vmax=unknown, interpolation="nearest",
              extent=(0, horizon, len(rows) - 0.5, -0.5))
    ax.set_yticks(range(len(rows)), labels)
    ax.set_xlabel("future horizon [s]")
    shown = sorted(set(np.concatenate(rows).tolist()))
    handles = [Patch(color=colours(c), label=names[c] if c < unknown else "unknown") for c in shown]
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.55), ncol=3, fontsize=8, frameon=False)


def qualitative_figure(run_dir: Path, out: Path, scenes: int = 3, num_samples: int = 20, which: str = "best",
                       stage: str = "test", indices: Sequence[int] | None = None, radius: float = 30.0) -> Path:
    """The figure for ``scenes`` windows of ``stage`` (or the windows ``indices``), each panel
    ``radius`` metres around its focus agent; returns ``out``."""
    run, samples = load_split(run_dir, which, stage)
    chosen = list(indices) if indices else pick_scenes(samples, scenes)
    batch: SceneBatch = run.datamodule.collate([samples[i] for i in chosen])
    model = run.system.model
    with torch.no_grad():
        multi, single = model.predict(batch, num_samples), model.predict(batch, 1)
    fig, axes = plt.subplots(2, len(chosen), figsize=(5.2 * len(chosen), 7.4), squeeze=False,
                             gridspec_kw={"height_ratios": [5, 1]})
    for scene, index in enumerate(chosen):  # the batch's scenes are the chosen windows, in order
        column = scene
        agent = focus_agent(batch, scene)
        agent_type = int(batch.agent_type[agent])
        sample = samples[index]
        plot_scene(batch, multi, scene, title=f"{sample.scenario}, frame {sample.anchor_frame}, N = {num_samples}",
                   ax=axes[0, column])
        last = batch.obs_pos[agent, -1].cpu()
        axes[0, column].plot(last[0], last[1], "o", ms=14, mfc="none", mec="darkgreen", mew=2, label="focus agent")
        axes[0, column].set_xlim(float(last[0]) - radius, float(last[0]) + radius)
        axes[0, column].set_ylim(float(last[1]) - radius, float(last[1]) + radius)
        axes[0, column].legend(loc="upper right", fontsize=7)
        intention_strip(axes[1, column], batch.fut_intent[agent].cpu().numpy(),
                        predicted_intention(single, agent, agent_type), agent_type, batch.dt)
        axes[1, column].set_title(f"focus agent ({schema.AGENT_TYPES[agent_type]}) intention", fontsize=10)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(out, dpi=110, bbox_inches="tight", metadata={"Software": None})
    plt.close(fig)
    return out


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m loki_exp.results.qualitative", description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path, help="a trained run's folder (with .hydra/ and checkpoints/)")
    parser.add_argument("--out", type=Path, default=Path("results/figures/qualitative.png"))
    parser.add_argument("--scenes", type=int, default=3, help="how many windows (default 3)")
    parser.add_argument("--index", type=int, nargs="*", default=None, help="these windows of the split instead")
    parser.add_argument("--samples", type=int, default=20, help="N sampled futures (default 20)")
    parser.add_argument("--ckpt", default="best", help="best (default), last, or a checkpoint path")
    parser.add_argument("--stage", default="test", choices=STAGES)
    parser.add_argument("--radius", type=float, default=30.0, help="half-width (m) of each panel around its focus agent")
    args = parser.parse_args(argv)
    return run_command(lambda: print(qualitative_figure(
        args.run_dir, args.out, args.scenes, args.samples, args.ckpt, args.stage, args.index, args.radius)))


if __name__ == "__main__":
    sys.exit(main())
