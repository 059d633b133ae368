"""FLOPs, wall time and fraction of a same-process matmul peak for LOKI and the baselines (issue 13).

    python benchmarks/flops.py                       # all models, 1 and 2 threads, scale curve
    python benchmarks/flops.py --models ours_ic_sg --threads 1
    python benchmarks/flops.py --profile             # + torch.profiler top ops (LOKI predict, train step)

For every model (built from its experiment's composed Hydra config, exactly what
``python -m loki_exp +experiment=NAME`` trains) and every torch thread count it prints

* a training step (``loss`` + backward + Adam) on a batch of ``--batch-size`` scenes x ``--agents``
  agents, and ``predict`` of one ``--agents``-agent scene with N = ``--samples``;
* for each: the FLOPs (``torch.utils.flop_counter.FlopCounterMode``: matmuls, convolutions and
  their backward; elementwise work is not counted), the median wall time, the achieved GFLOP/s,
  and that rate as a fraction of the matmul peak, i.e. the ``--peak-size`` fp32 matmul loop timed
  in this same process for 0.5 s before and after each figure (median of its ~50 ms chunks; the
  mean of the two brackets), so the peak sees the same machine load as the figure; a figure whose
  brackets differ by more than 1.5 x is marked ``[! load changed]``. ``floor`` = FLOPs / peak, the
  time at 100 % of peak; ``x floor`` = wall time / floor.

Ratios are the figures to read on a shared machine: the absolute times move with the load, the
fractions of a peak measured alongside much less. The scale curve times one scene's LOKI
``predict`` (N = ``--samples``) from 10 to 200 agents, both at the test scenes' fixed area (agents
start within +-15 m, so density grows with the count) and at constant density (the area grows with
the count, ~20 agents per 30 m x 30 m), with the fitted log-log slope of time and of FLOPs.

Scenes are the shared hand-made test scenes (tests/scenes.py: constant velocity with gentle turns,
a third pedestrians), which exercise the same graph sizes as LOKI data.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import statistics
import sys
import time
from pathlib import Path
from typing import Callable, Sequence

import numpy as np
import torch
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate
from torch.utils.flop_counter import FlopCounterMode

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))  # the shared scene maker of the tests

from scenes import make_scene  # noqa: E402

from loki_exp import runtime  # noqa: E402
from loki_exp.data.batch import collate_scenes  # noqa: E402

MODELS = ("ours_ic_sg", "sgan", "stgcnn", "pecnet", "evolvegraph")


# ------------------------------------------------------------------------------------ helpers
def build(experiment: str, overrides: Sequence[str] = ()):
    """The experiment's model as ``python -m loki_exp +experiment=NAME [overrides]`` builds it."""
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose("config", overrides=[f"+experiment={experiment}", *overrides])
    torch.manual_seed(0)
    if cfg.get("allocator_cache_mb"):  # the allocator a run uses (loki_exp.runtime)
        runtime.keep_freed_memory(int(cfg.allocator_cache_mb))
    return instantiate(cfg.model), cfg


def timed(fn: Callable[[], object], warmup: int, min_calls: int, budget_s: float) -> list[float]:
    """Wall times of ``fn`` after ``warmup`` calls: at least ``min_calls``, more while under ``budget_s``."""
    for _ in range(warmup):
        fn()
    times: list[float] = []
    spent = 0.0
    while len(times) < min_calls or (spent < budget_s and len(times) < 200):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
        spent += times[-1]
    return times


def matmul_peak(size: int, seconds: float) -> float:
    """fp32 FLOP/s of a ``size`` x ``size`` matmul loop: median over chunks of ~50 ms."""
    a = torch.randn(size, size)
    b = torch.randn(size, size)
    out = torch.empty(size, size)
    flop = 2.0 * size**3
    for _ in range(3):
        torch.mm(a, b, out=out)
    start = time.perf_counter()
    torch.mm(a, b, out=out)
    per = max(time.perf_counter() - start, 1e-6)
    chunk = max(1, int(0.05 / per))
    rates = []
    end = time.perf_counter() + seconds
    while time.perf_counter() < end or len(rates) < 5:
        start = time.perf_counter()
        for _ in range(chunk):
            torch.mm(a, b, out=out)
        rates.append(chunk * flop / (time.perf_counter() - start))
    return statistics.median(rates)


def count_flops(fn: Callable[[], object]) -> int:
    with FlopCounterMode(display=False) as counter:
        fn()
    return int(counter.get_total_flops())


def spread(sample, rng: np.random.Generator, side: float):
    """The scene with every agent (its whole track) and road node shifted by a random offset so the
    scene covers ~``side`` x ``side`` m instead of the generator's 30 x 30 m (constant density)."""
    extra = max(side - 30.0, 0.0) / 2
    shift = rng.uniform(-extra, extra, (sample.obs_pos.shape[0], 1, 2)).astype(np.float32)
    road_shift = rng.uniform(-extra, extra, sample.road_pos.shape).astype(np.float32)
    return dataclasses.replace(
        sample, obs_pos=sample.obs_pos + shift, fut_pos=sample.fut_pos + shift, road_pos=sample.road_pos + road_shift)


def add_overrides_argument(parser: argparse.ArgumentParser) -> None:
    """``--set KEY=VALUE`` (repeatable): Hydra overrides of the benchmarked experiments' configs."""
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                        help="a config override for every model built, e.g. model.dropout_masks=uniform")


def slope(xs: list[float], ys: list[float]) -> float:
    return float(np.polyfit(np.log(xs), np.log(ys), 1)[0])


# --------------------------------------------------------------------------------- one model
class Bench:
    def __init__(self, experiment: str, args: argparse.Namespace):
        self.name = experiment
        self.model, cfg = build(experiment, getattr(args, "overrides", ()))
        self.radii = dict(agent_radius=float(cfg.data.agent_radius), road_radius=float(cfg.data.road_radius))
        rng = np.random.default_rng(0)
        scenes = [make_scene(rng, num_agents=args.agents, num_roads=4, scenario=f"s{i}") for i in range(args.batch_size)]
        self.model.fit_data_statistics(scenes)
        self.scenes = scenes
        self.batch = collate_scenes(scenes, **self.radii)
        self.one = collate_scenes(scenes[:1], **self.radii)
        self.samples = args.samples
        # Every parameter under one Adam (SocialGAN: loss() is its generator objective, best_k
        # samples + the adversarial term through D; its D step is a cheaper separate batch).
        self.optimizer = torch.optim.Adam(self.model.parameters(), lr=float(cfg.system.lr))
        self.params = sum(p.numel() for p in self.model.parameters())

    def train_step(self, before_update: Callable[[torch.nn.Module], None] | None = None) -> None:
        """loss + backward + Adam; ``before_update(model)`` runs between the backward and the
        update (``two_cores.py``'s gradient averaging)."""
        self.model.train()
        self.optimizer.zero_grad()
        self.model.loss(self.batch)["total"].backward()
        if before_update is not None:
            before_update(self.model)
        self.optimizer.step()

    def predict(self) -> None:
        self.model.eval()
        with torch.inference_mode():
            forecast = self.model.predict(self.one, self.samples)
        assert forecast.traj.shape[0] == self.samples


def line(label: str, flop: int, times: list[float], brackets: tuple[float, float]) -> str:
    """One figure; ``brackets`` = the matmul peak before and after it (their mean is the peak). A
    figure whose brackets differ by more than 1.5 x saw the machine's load change: marked, not to
    be read."""
    peak = sum(brackets) / 2
    median = statistics.median(times)
    rate = flop / median
    floor = flop / peak
    return (f"  {label:<7} {flop / 1e9:7.3f} GFLOP  {median * 1e3:8.1f} ms median ({len(times):3d} calls)  "
            f"{rate / 1e9:6.2f} GFLOP/s = {100 * rate / peak:5.1f} % of peak  "
            f"floor {floor * 1e3:7.1f} ms -> {median / floor:6.1f} x floor"
            + ("  [! load changed]" if max(brackets) > 1.5 * min(brackets) else ""))


# ------------------------------------------------------------------------------------- main
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--models", nargs="+", default=list(MODELS), help="experiment names")
    parser.add_argument("--threads", nargs="+", type=int, default=[1, 2])
    parser.add_argument("--batch-size", type=int, default=32, help="scenes per training batch (paper: 32)")
    parser.add_argument("--agents", type=int, default=20, help="agents per scene")
    parser.add_argument("--samples", type=int, default=20, help="N of the prediction")
    parser.add_argument("--budget", type=float, default=3.0, help="seconds of timed calls per figure (min 5 calls)")
    parser.add_argument("--peak-size", type=int, default=512)
    parser.add_argument("--scale", nargs="*", type=int, default=[10, 20, 50, 100, 200],
                        help="agent counts of the LOKI scale curve (none: skip)")
    parser.add_argument("--profile", action="store_true", help="torch.profiler top ops of LOKI predict and train step")
    parser.add_argument("--profile-rows", type=int, default=8, help="ops listed per profile")
    add_overrides_argument(parser)
    args = parser.parse_args()

    print(f"torch {torch.__version__}, {torch.get_num_threads()} default threads; batch {args.batch_size} scenes x "
          f"{args.agents} agents, predict one {args.agents}-agent scene at N = {args.samples}; peak = "
          f"{args.peak_size}x{args.peak_size} fp32 matmul loop, measured before and after each figure")
    benches = [Bench(name, args) for name in args.models]
    flops = {}
    torch.set_num_threads(1)
    for b in benches:
        flops[b.name] = (count_flops(b.train_step), count_flops(b.predict))

    speed: dict[tuple[str, int], tuple[float, float, float]] = {}
    for threads in args.threads:
        torch.set_num_threads(threads)
        print(f"\n== torch threads: {threads}")
        for b in benches:
            # the peak brackets each figure (0.5 s before, 0.5 s after; their mean), so a change of
            # the machine's load during the figure moves the peak with it
            p0 = matmul_peak(args.peak_size, 0.5)
            train = timed(b.train_step, warmup=2, min_calls=5, budget_s=args.budget)
            p1 = matmul_peak(args.peak_size, 0.5)
            pred = timed(b.predict, warmup=2, min_calls=5, budget_s=args.budget)
            p2 = matmul_peak(args.peak_size, 0.5)
            speed[b.name, threads] = (statistics.median(train), statistics.median(pred), (p0 + p1 + p2) / 3)
            print(f"{b.name} ({type(b.model).__name__}, {b.params / 1e6:.3f} M parameters); peak before/between/after "
                  f"{p0 / 1e9:.1f} / {p1 / 1e9:.1f} / {p2 / 1e9:.1f} GFLOP/s")
            print(line("train", flops[b.name][0], train, (p0, p1)) +
                  f"  {args.batch_size / statistics.median(train):7.1f} scenes/s")
            print(line("predict", flops[b.name][1], pred, (p1, p2)))

    if len(args.threads) > 1:
        t0, t1 = args.threads[0], args.threads[-1]
        print(f"\n== {t1} threads against {t0}: speed-up of wall time (matmul peak speed-up alongside)")
        for b in benches:
            tr0, pr0, pk0 = speed[b.name, t0]
            tr1, pr1, pk1 = speed[b.name, t1]
            print(f"  {b.name:<12} train {tr0 / tr1:5.2f} x   predict {pr0 / pr1:5.2f} x   (peak {pk1 / pk0:5.2f} x)")

    if args.scale:
        torch.set_num_threads(args.threads[0])
        print(f"\n== scale: LOKI (ours_ic_sg) predict of one scene, N = {args.samples}, {args.threads[0]} thread(s)")
        model, cfg = build("ours_ic_sg")
        radii = dict(agent_radius=float(cfg.data.agent_radius), road_radius=float(cfg.data.road_radius))
        rng = np.random.default_rng(1)
        model.fit_data_statistics([make_scene(rng, num_agents=args.agents, num_roads=4) for _ in range(8)])
        model.eval()
        peak = matmul_peak(args.peak_size, 1.0)
        print(f"  peak {peak / 1e9:.1f} GFLOP/s; columns: agents, GFLOP, median ms, % of peak")
        for mode in ("fixed area (30 x 30 m)", "constant density (~20 agents / 30 x 30 m)"):
            rows = []
            for n in args.scale:
                sample = make_scene(rng, num_agents=n, num_roads=4, scenario=f"scale{n}")
                if mode.startswith("constant"):
                    sample = spread(sample, rng, 30.0 * math.sqrt(n / 20))
                one = collate_scenes([sample], **radii)

                def run(one=one):
                    with torch.inference_mode():
                        model.predict(one, args.samples)

                flop = count_flops(run)
                median = statistics.median(timed(run, warmup=1, min_calls=3, budget_s=1.5))
                rows.append((n, flop, median))
            print(f"  {mode}:")
            for n, flop, median in rows:
                print(f"    {n:4d} agents  {flop / 1e9:8.3f} GFLOP  {median * 1e3:9.1f} ms  {100 * flop / median / peak:5.1f} %")
            ns = [r[0] for r in rows]
            print(f"    fitted exponent (log-log slope, {ns[0]}..{ns[-1]} agents): time {slope(ns, [r[2] for r in rows]):.2f}, "
                  f"FLOPs {slope(ns, [r[1] for r in rows]):.2f}; time per agent {rows[0][2] / ns[0] * 1e3:.2f} -> "
                  f"{rows[-1][2] / ns[-1] * 1e3:.2f} ms")

    if args.profile:
        from torch.profiler import ProfilerActivity, profile

        torch.set_num_threads(args.threads[0])
        b = next((b for b in benches if b.name == "ours_ic_sg"), None) or Bench("ours_ic_sg", args)
        for label, fn in (("predict, one 20-agent scene, N = 20", b.predict),
                          (f"training step, {args.batch_size} scenes x {args.agents} agents", b.train_step)):
            fn(), fn()
            with profile(activities=[ProfilerActivity.CPU]) as prof:
                fn()
            print(f"\n== torch.profiler, LOKI {label}, {args.threads[0]} thread(s), top {args.profile_rows} by self CPU time")
            print(prof.key_averages().table(sort_by="self_cpu_time_total", row_limit=args.profile_rows))


if __name__ == "__main__":
    main()
