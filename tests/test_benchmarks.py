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
    assert len(ratios) == len(two_cores.SETUPS) - 1 and all(r >= 0 for r in ratios)  # a busy machine can starve two threads to ~0.00 x
    args = two_cores.argparse.Namespace(experiment="ours_ic_sg", batch_size=2, agents=4, seconds=0.1, samples=20)
    assert two_cores.throughput(args, two_cores.Setup(2, 1)) > 0  # scenes per second, summed over both


def test_two_cores_halves_run_half_the_batch_each():
    import two_cores

    assert two_cores.scenes_per_step(32, two_cores.SETUPS["one thread"]) == 32
    assert two_cores.scenes_per_step(32, two_cores.SETUPS["side by side"]) == 32
    assert two_cores.scenes_per_step(32, two_cores.SETUPS["data parallel"]) == 16
    assert two_cores.scenes_per_step(32, two_cores.SETUPS["halves side by side"]) == 16
    assert not two_cores.SETUPS["halves side by side"].shared  # no reduction: the ceiling of data parallel


def gradient_of_rank(rank: int, store: str, results) -> None:
    """A spawned process: the gradient of 3 x its rank + 1 times a fixed linear model's output sum,
    before and after :func:`two_cores.average_gradients` over two processes."""
    import torch
    import torch.distributed as dist

    import two_cores

    torch.distributed.init_process_group("gloo", init_method=f"file://{store}", rank=rank, world_size=2)
    model = torch.nn.Linear(2, 1)
    with torch.no_grad():
        model.weight.copy_(torch.tensor([[1.0, -1.0]]))
    ((3 * rank + 1) * model(torch.tensor([[1.0, 2.0]])).sum()).backward()
    own = model.weight.grad.clone()
    two_cores.average_gradients(model)
    results.put((rank, own.tolist(), model.weight.grad.tolist(), model.bias.grad.tolist()))
    dist.destroy_process_group()


def test_data_parallel_processes_step_on_the_mean_of_their_gradients(tmp_path):
    import multiprocessing as mp

    context = mp.get_context("spawn")
    results = context.Queue()
    workers = [context.Process(target=gradient_of_rank, args=(rank, str(tmp_path / "store"), results))
               for rank in (0, 1)]
    for worker in workers:
        worker.start()
    got = dict((r[0], r[1:]) for r in (results.get(timeout=120) for _ in workers))
    for worker in workers:
        worker.join()
    assert got[0][0] == [[1.0, 2.0]] and got[1][0] == [[4.0, 8.0]]  # d/dw of k * (w . x + b) = k x
    for rank in (0, 1):  # both now hold the mean: (1 + 4) / 2 x, bias (1 + 4) / 2
        assert got[rank][1] == [[2.5, 5.0]] and got[rank][2] == [2.5]


def test_benchmarks_build_the_experiment_with_its_overrides():
    import argparse

    from flops import Bench
    from torch import nn

    from loki_exp.models.layers import BernoulliDropout, UniformMaskDropout

    def dropout_kinds(overrides):
        args = argparse.Namespace(batch_size=2, agents=4, samples=20, overrides=overrides)
        return {type(m) for m in Bench("ours_ic_sg", args).model.modules() if isinstance(m, nn.Dropout)}

    assert dropout_kinds([]) == {BernoulliDropout}  # the experiment as the main job builds it
    assert dropout_kinds(["model.dropout_masks=uniform"]) == {UniformMaskDropout}
