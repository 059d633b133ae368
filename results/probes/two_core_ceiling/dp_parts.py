"""Where a data-parallel step's time goes: compute, the gradient all_reduce, Adam; two one-thread processes, 16 scenes each."""
import sys, time, statistics, argparse, tempfile, os
sys.path.insert(0, "/work/main/benchmarks"); sys.path.insert(0, "/work/main/tests")
import torch, torch.distributed as dist, torch.multiprocessing as mp

def work(rank, store, mode, seconds):
    torch.set_num_threads(1)
    import flops, two_cores
    b = flops.Bench("ours_ic_sg", argparse.Namespace(batch_size=16, agents=20, samples=20, overrides=[]))
    dist.init_process_group("gloo", init_method=f"file://{store}", rank=rank, world_size=2)
    parts = {"compute": [], "wait+reduce": [], "reduce_only": [], "adam": [], "step": []}
    for i in range(int(seconds / 0.5)):
        t0 = time.perf_counter()
        b.model.train(); b.optimizer.zero_grad()
        b.model.loss(b.batch)["total"].backward()
        t1 = time.perf_counter()
        if mode == "reduce":
            two_cores.average_gradients(b.model)
        elif mode == "barrier":
            dist.barrier()
        t2 = time.perf_counter()
        if mode == "reduce":
            two_cores.average_gradients(b.model)  # a second reduce right after: both processes arrive together
        t3 = time.perf_counter()
        b.optimizer.step()
        t4 = time.perf_counter()
        if i >= 2:
            parts["compute"].append(t1 - t0); parts["wait+reduce"].append(t2 - t1); parts["reduce_only"].append(t3 - t2)
            parts["adam"].append(t4 - t3); parts["step"].append(t4 - t0 - (t3 - t2))
    if rank == 0 or True:
        print(mode, rank, {k: round(1000 * statistics.mean(v), 1) for k, v in parts.items()},
              "mean step", round(1000 * statistics.mean(parts["step"]), 1), flush=True)
    dist.destroy_process_group()

if __name__ == "__main__":
    for mode in ("none", "reduce", "none", "reduce"):
        store = tempfile.mktemp(); mp.spawn(work, args=(store, mode, 8.0), nprocs=2)
