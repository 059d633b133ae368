"""Models shipped inside the package, one folder each, written by ``python -m loki_exp.predict bundle RUN_DIR``.

A folder holds ``weights.pt`` (the model's state dict only, loaded with ``weights_only=True``),
``config.yaml`` (the training run's composed model config, window lengths and graph radii, so the
architecture is rebuilt exactly as trained), ``card.json`` (training command, test metrics, source
run, checksum) and a generated ``README.md``. ``ours_ic_sg`` is the default of
``python -m loki_exp.predict``.
"""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parent


def available() -> list[str]:
    """Names of the bundled models (folders holding weights and config)."""
    return sorted(p.name for p in ROOT.iterdir() if (p / "weights.pt").is_file() and (p / "config.yaml").is_file())
