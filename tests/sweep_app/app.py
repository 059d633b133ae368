"""A Hydra app as small as a sweep job can be, for the resumable sweeper's tests (tests/test_sweep.py).

Each job appends its ``x`` to ``<sweep dir>/launched.txt``, then fails when ``x`` equals the
environment's ``SWEEP_APP_FAIL``, sleeps when it equals ``SWEEP_APP_SLEEP``, and otherwise writes
a complete metrics.json (identity and ``test/N1/count/all``). Environment variables, not overrides,
so that they do not move the job folders (``override_dirname``).
"""

import json
import os
import time
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig


@hydra.main(version_base="1.3", config_path="conf", config_name="sweep")
def main(cfg: DictConfig) -> float:
    hydra_cfg = HydraConfig.get()
    with open(Path(hydra_cfg.sweep.dir) / "launched.txt", "a") as log:
        log.write(f"{cfg.x}\n")
    if str(cfg.x) == os.environ.get("SWEEP_APP_FAIL"):
        raise RuntimeError(f"job x={cfg.x} failed on purpose")
    if str(cfg.x) == os.environ.get("SWEEP_APP_SLEEP"):
        time.sleep(60)
    payload = {"experiment": "toy", "model": "toy", "data": "none", "seed": int(cfg.seed), "protocol": "per_agent",
               "config": {"system": {"num_samples": [1]}}, "test/N1/count/all": 1, "test/N1/ADE/all": float(cfg.x)}
    (Path(hydra_cfg.runtime.output_dir) / "metrics.json").write_text(json.dumps(payload))
    return float(cfg.x)


if __name__ == "__main__":
    main()
