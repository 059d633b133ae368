"""``python -m loki_exp.results.export SWEEP_DIR... --dest results/runs``: a sweep's runs, small enough
to commit.

For each sweep folder, copies into ``DEST/<sweep name>/<sweep folder name>/`` every job's
``metrics.json`` and ``.hydra/overrides.yaml``, and the sweep's ``sweep.json`` (the grid, so that
failed jobs stay visible as missing cells): nothing else (no checkpoints, logs or TensorBoard files).
The sweep name is the sweep's config name (``table2_3``, ``annotation_frequency``, ...). A folder
exported before is replaced, so exporting a resumed sweep again brings it up to date.
"""

from __future__ import annotations

import argparse
import json
import logging
import shutil
import sys
from pathlib import Path
from typing import Sequence

import yaml

from loki_exp.cli import run_command
from loki_exp.sweep import METRICS_FILE, STATUS_FILE

log = logging.getLogger(__name__)

#: What is copied from each job folder (relative paths).
JOB_FILES: tuple[str, ...] = (METRICS_FILE, ".hydra/overrides.yaml")


def sweep_name(sweep_dir: Path) -> str:
    """The sweep's config name, from sweep.json or Hydra's multirun.yaml; else the parent folder's name."""
    status = sweep_dir / STATUS_FILE
    if status.is_file():
        name = json.loads(status.read_text()).get("config_name")
        if name:
            return str(name)
    multirun = sweep_dir / "multirun.yaml"
    if multirun.is_file():
        name = ((yaml.safe_load(multirun.read_text()) or {}).get("hydra") or {}).get("job", {}).get("config_name")
        if name:
            return str(name)
    return sweep_dir.resolve().parent.name


def job_folders(sweep_dir: Path) -> list[Path]:
    """Every folder under the sweep holding a metrics.json or a Hydra job record (overrides.yaml)."""
    found = {p.parent for p in sweep_dir.rglob(METRICS_FILE)}
    found |= {p.parent.parent for p in sweep_dir.rglob("overrides.yaml") if p.parent.name == ".hydra"}
    return sorted(found)


def export_sweep(sweep_dir: Path, dest: Path) -> Path:
    """Copy one sweep's small files into ``dest/<name>/<folder>``; returns that folder."""
    sweep_dir = Path(sweep_dir)
    if not sweep_dir.is_dir():
        raise FileNotFoundError(f"{sweep_dir}: not a folder")
    target = Path(dest) / sweep_name(sweep_dir) / sweep_dir.resolve().name
    if target.resolve() == sweep_dir.resolve() or sweep_dir.resolve() in target.resolve().parents:
        raise ValueError(f"{target} would be inside the sweep {sweep_dir} it is copied from")
    if target.exists():
        shutil.rmtree(target)
    copied = 0
    for job in job_folders(sweep_dir):
        for name in JOB_FILES:
            source = job / name
            if source.is_file():
                out = target / job.relative_to(sweep_dir) / name
                out.parent.mkdir(parents=True, exist_ok=True)
                shutil.copyfile(source, out)
                copied += name == METRICS_FILE
    if (sweep_dir / STATUS_FILE).is_file():
        target.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(sweep_dir / STATUS_FILE, target / STATUS_FILE)
    if not target.exists():
        raise FileNotFoundError(f"{sweep_dir}: no job folders (metrics.json or .hydra/overrides.yaml) found")
    log.info("%s -> %s: %d metrics.json", sweep_dir, target, copied)
    return target


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m loki_exp.results.export", description=__doc__.splitlines()[0])
    parser.add_argument("sweeps", nargs="+", type=Path, help="sweep folders (hydra.sweep.dir of each sweep)")
    parser.add_argument("--dest", type=Path, default=Path("results/runs"), help="default: results/runs")
    args = parser.parse_args(argv)

    def export_all() -> None:
        for sweep in args.sweeps:
            print(export_sweep(sweep, args.dest))

    return run_command(export_all)


if __name__ == "__main__":
    sys.exit(main())
