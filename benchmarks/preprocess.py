"""Preprocessing at LOKI's scale: a LOKI-format folder -> cached samples, cold and warm (issue 13).

    python -m loki_exp.data.sumo generate --preset loki --out /tmp/loki_preset --seed 0 --jobs 2
    python benchmarks/preprocess.py --root /tmp/loki_preset

Builds the sample source exactly as ``python -m loki_exp data=loki data.root=ROOT`` does (the
composed Hydra config, ``conf/data/loki.yaml``) with a fresh, empty cache folder, then:

* **cold**: ``load`` of every split from the raw folder (read, check, split, window, write the cache);
* **warm**: a new source on the same cache folder, ``load`` of every split (fingerprint the raw
  files, read the cache entry).

Each is also given as CPU time of this process and its children (``resource.getrusage``), so a
figure from a busy machine can be read next to the CPU it took, and with the sample counts (the
same cold and warm, or the benchmark fails). Target (issue 13): cold <= 60 s, warm <= 2 s.
"""

from __future__ import annotations

import argparse
import resource
import sys
import tempfile
import time
from pathlib import Path

from hydra import compose, initialize_config_dir
from hydra.utils import instantiate

from loki_exp.data.schema import SPLITS

ROOT = Path(__file__).resolve().parents[1]


def cpu_seconds() -> float:
    usage = [resource.getrusage(who) for who in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN)]
    return sum(u.ru_utime + u.ru_stime for u in usage)


def build_source(root: Path, cache_dir: Path):
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose("config", overrides=["data=loki", f"data.root={root}", f"paths.cache_dir={cache_dir}"])
    return instantiate(cfg.data.source)


def load_all(root: Path, cache_dir: Path) -> tuple[float, float, dict[str, int]]:
    """(wall s, CPU s, samples per split) of loading every split through a new source."""
    source = build_source(root, cache_dir)
    wall, cpu = time.perf_counter(), cpu_seconds()
    counts = {split: len(source.load(split)) for split in SPLITS}
    return time.perf_counter() - wall, cpu_seconds() - cpu, counts


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--root", type=Path, required=True, help="a LOKI-format folder (scenario_NNN/...)")
    args = parser.parse_args()
    scenarios = sum(1 for p in args.root.iterdir() if p.is_dir())
    files = sum(1 for p in args.root.rglob("*") if p.is_file())
    print(f"{args.root}: {scenarios} scenario folders, {files} files")
    with tempfile.TemporaryDirectory(prefix="loki-cache-") as cache:
        cold = load_all(args.root, Path(cache))
        warm = load_all(args.root, Path(cache))
    for label, (wall, cpu, counts) in (("cold", cold), ("warm", warm)):
        print(f"  {label}: {wall:7.2f} s wall  {cpu:7.2f} s CPU   samples {counts}")
    if cold[2] != warm[2]:
        print("error: the warm load returned other sample counts than the cold one", file=sys.stderr)
        return 1
    print(f"  targets: cold <= 60 s ({'met' if cold[0] <= 60 else 'missed'}), "
          f"warm <= 2 s ({'met' if warm[0] <= 2 else 'missed'})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
