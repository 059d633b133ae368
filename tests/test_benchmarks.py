"""The speed benchmarks' own arithmetic (benchmarks/op_times.py), and that the scripts run end to end."""

from __future__ import annotations

import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import op_times  # noqa: E402


def test_op_times_counts_each_matmul_with_its_flops():
    a, b, bias = torch.randn(6, 4), torch.randn(4, 3), torch.randn(3)
    times = op_times.OpTimes()
    with times:
        torch.mm(a, b)
        torch.addmm(bias, a, b)
        torch.relu(a)
    assert times.calls["mm.default"] == 1 and times.calls["addmm.default"] == 1
    assert sum(times.matmul_flops.values()) == 2 * (2 * 6 * 4 * 3)
    assert set(times.matmul_calls.values()) == {1} and len(times.matmul_calls) == 2  # one line per (op, shape)
    assert times.seconds["relu.default"] > 0.0


def test_op_times_reports_every_phase(monkeypatch, capsys):
    monkeypatch.setattr(sys, "argv", ["op_times.py", "--batch-size", "2", "--agents", "4", "--warmup", "1", "--rows", "3"])
    op_times.main()
    out = capsys.readouterr().out
    for phase in ("== forward (loss):", "== backward:", "== Adam step:", "== matmuls:"):
        assert phase in out
    assert "% of peak" in out


def test_two_cores_reports_both_ways_against_one_thread(monkeypatch, capsys):
    import two_cores

    monkeypatch.setattr(sys, "argv", ["two_cores.py", "--batch-size", "2", "--agents", "4", "--seconds", "0.2",
                                      "--rounds", "1"])
    two_cores.main()
    out = capsys.readouterr().out
    round_line = next(line for line in out.splitlines() if line.strip().startswith("round 1:"))
    assert all(name in round_line for name in two_cores.SETUPS)
    median = next(line for line in out.splitlines() if "median against one thread" in line)
    ratios = [float(part.split()[-2]) for part in median.split(":", 1)[1].split(";")]
    assert len(ratios) == 2 and all(r >= 0 for r in ratios)  # a busy machine can starve two threads to ~0.00 x
    args = two_cores.argparse.Namespace(experiment="ours_ic_sg", batch_size=2, agents=4, seconds=0.1, samples=20)
    assert two_cores.throughput(args, processes=2, threads=1) > 0  # scenes per second, summed over both


def test_benchmarks_build_the_experiment_with_its_overrides():
    import argparse

    from flops import Bench
    from torch import nn

    from loki_exp.models.layers import UniformMaskDropout

    def dropout_kinds(overrides):
        args = argparse.Namespace(batch_size=2, agents=4, samples=20, overrides=overrides)
        return {type(m) for m in Bench("ours_ic_sg", args).model.modules() if isinstance(m, nn.Dropout)}

    assert dropout_kinds([]) == {nn.Dropout}  # the experiment as the main job builds it
    assert dropout_kinds(["model.dropout_masks=uniform"]) == {UniformMaskDropout}
