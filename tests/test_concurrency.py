"""Two processes on one cache folder: a preset is generated once, a sample-cache entry built once,
and nobody's folder is replaced while it is read (issue: a sweep from an empty cache crashed)."""

from __future__ import annotations

import json
import multiprocessing
import os
import pickle
import subprocess
import sys
import time
from pathlib import Path

import pytest

from loki_exp.data import cache as cache_module
from loki_exp.data.sumo import source
from loki_exp.data.sumo.generate import MANIFEST

WINDOWS = dict(obs_len=15, pred_len=25, stride=5, intent_horizon=4, val_fraction=0.25, test_fraction=0.25,
               split_seed=0)
FORK = multiprocessing.get_context("fork")  # the children inherit the monkeypatched stand-ins


def _in_two_processes(target, *args) -> list[int]:
    """Start ``target(*args, index)`` in two processes at once; their exit codes."""
    procs = [FORK.Process(target=target, args=(*args, i)) for i in range(2)]
    for proc in procs:
        proc.start()
    for proc in procs:
        proc.join(60)
    return [proc.exitcode for proc in procs]


def _build_entry(cache_dir: Path, log: Path, out: Path, index: int) -> None:
    def slow_build() -> dict:
        with log.open("a") as handle:
            handle.write(f"build {os.getpid()}\n")
        time.sleep(0.5)  # long enough for the other process to arrive while this one builds
        return {"value": 42, "by": "first"}

    value = cache_module.cached({"k": "shared"}, slow_build, cache_dir, name="shared")
    (out / f"value{index}.pkl").write_bytes(pickle.dumps(value))


def test_two_processes_build_one_cache_entry_once(tmp_path: Path) -> None:
    log = tmp_path / "builds.log"
    assert _in_two_processes(_build_entry, tmp_path / "cache", log, tmp_path) == [0, 0]
    assert len(log.read_text().splitlines()) == 1  # the second process waited and read the entry
    values = [pickle.loads((tmp_path / f"value{i}.pkl").read_bytes()) for i in range(2)]
    assert values == [{"value": 42, "by": "first"}] * 2
    assert (tmp_path / "cache" / ".locks" / "shared.pkl.lock").exists()


def _fake_generate(log: Path):
    def generate(preset: str, out: Path, seed: int, jobs: int = 1) -> list:
        with log.open("a") as handle:
            handle.write(f"generate {os.getpid()}\n")
        out.mkdir(parents=True)
        (out / "scenario_000").mkdir()
        time.sleep(0.5)
        (out / "scenario_000" / "marker.txt").write_text(str(os.getpid()))
        (out / MANIFEST).write_text(json.dumps({"preset": preset, "seed": seed}))
        return []
    return generate


def _ensure(cache_dir: Path, log: Path, index: int) -> None:
    source.generate = _fake_generate(log)
    folder = source.ensure_generated("tiny", 0, cache_dir)
    with log.open("a") as handle:
        handle.write(f"uses {(folder / 'scenario_000' / 'marker.txt').read_text()}\n")


def test_two_processes_generate_a_preset_once_and_use_the_same_folder(tmp_path: Path) -> None:
    log = tmp_path / "events.log"
    assert _in_two_processes(_ensure, tmp_path / "cache", log) == [0, 0]
    lines = log.read_text().splitlines()
    generated = [line.split()[1] for line in lines if line.startswith("generate")]
    used = [line.split()[1] for line in lines if line.startswith("uses")]
    assert len(generated) == 1 and used == generated * 2
    assert sorted(p.name for p in (tmp_path / "cache" / "synth").iterdir()) == ["tiny-seed0"]  # no temp left


def _read_while_other_regenerates(cache_dir: Path, log: Path, index: int) -> None:
    """Process 0 reads the preset (slowly) through the lock; process 1 finds it stale meanwhile."""
    source.generate = _fake_generate(log)
    if index == 0:
        with source.preset_lock("tiny", 0, cache_dir):
            marker = source.preset_folder("tiny", 0, cache_dir) / "scenario_000" / "marker.txt"
            time.sleep(1.0)  # a long read of the folder's files
            with log.open("a") as handle:
                handle.write(f"read {marker.read_text()}\n")  # still there: nobody deleted it
    else:
        time.sleep(0.2)
        source.generator_fingerprint = lambda: "newer-code"  # this process's code differs
        source.ensure_generated("tiny", 0, cache_dir)


def test_a_stale_folder_is_not_replaced_while_another_process_reads_it(tmp_path: Path) -> None:
    cache_dir, log = tmp_path / "cache", tmp_path / "events.log"
    source.generate, saved = _fake_generate(log), source.generate
    try:
        source.ensure_generated("tiny", 0, cache_dir)
    finally:
        source.generate = saved
    assert _in_two_processes(_read_while_other_regenerates, cache_dir, log) == [0, 0]
    lines = log.read_text().splitlines()
    assert [line.split()[0] for line in lines] == ["generate", "read", "generate"]  # regenerated after the read


READ_TINY = """
import hashlib, logging, pickle, sys
logging.basicConfig(level=logging.INFO, format="%(name)s: %(message)s")
from loki_exp.data.sumo.source import SynthSource
windows = dict(obs_len=15, pred_len=25, stride=5, intent_horizon=4, val_fraction=0.25, test_fraction=0.25, split_seed=0)
src = SynthSource("tiny", 0, sys.argv[1], windows)
samples = [s for split in ("train", "val", "test") for s in src.load(split)]
digest = hashlib.sha256(b"".join(s.obs_pos.tobytes() + s.fut_pos.tobytes() for s in samples)).hexdigest()
print("samples", len(samples), digest)
"""


@pytest.mark.slow
def test_two_processes_on_an_empty_cache_generate_the_tiny_preset_once(tmp_path: Path) -> None:
    """The real generator: two processes started together, identical samples, one generation."""
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    procs = [subprocess.Popen([sys.executable, "-c", READ_TINY, str(tmp_path / "cache")], env=env, text=True,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE) for _ in range(2)]
    outputs = [proc.communicate(timeout=600) for proc in procs]
    assert [proc.returncode for proc in procs] == [0, 0], outputs[0][1][-2000:] + outputs[1][1][-2000:]
    logs = "".join(err for _, err in outputs)
    assert logs.count("generating the SUMO benchmark preset 'tiny'") == 1, logs[-3000:]
    assert "waiting for another process building the SUMO preset" in logs
    results = [out.strip().splitlines()[-1] for out, _ in outputs]
    assert results[0] == results[1] and int(results[0].split()[1]) > 0


def _generate_cli(out: Path, log: Path, index: int) -> None:
    """``generate`` into one --out folder from two processes: one writes, the other finds it full."""
    import loki_exp.data.sumo.generate as gen

    def fake_network(preset_name: str, seed: int, network: int, folder: str, traffic_seed=None, spec=None):
        with log.open("a") as handle:
            handle.write(f"network {os.getpid()}\n")
        (Path(folder) / f"scenario_{network:03d}").mkdir()
        time.sleep(0.3)
        return gen.NetworkReport(network, "fake", 1, 1, {}, 0.0, {})

    gen.generate_network = fake_network
    try:
        gen.generate("tiny", out, 0)
    except FileExistsError as err:
        with log.open("a") as handle:
            handle.write(f"refused {err}\n")


def test_two_generators_into_one_folder_do_not_mix(tmp_path: Path) -> None:
    log = tmp_path / "events.log"
    assert _in_two_processes(_generate_cli, tmp_path / "out", log) == [0, 0]
    lines = log.read_text().splitlines()
    writers = {line.split()[1] for line in lines if line.startswith("network")}
    assert len(writers) == 1 and sum(line.startswith("refused") for line in lines) == 1
    assert "is not empty; the generator writes into a new folder" in log.read_text()
    assert (tmp_path / "out" / MANIFEST).is_file()
