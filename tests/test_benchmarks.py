"""The speed benchmarks' own arithmetic (benchmarks/op_times.py), and that the script runs end to end."""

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
