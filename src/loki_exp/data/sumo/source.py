"""``data=synth``: the SUMO benchmark as a SampleSource, generated on first use and cached.

The preset is generated into ``cache_dir/synth/<preset>-seed<seed>/`` (a traffic draw on seed's
networks into ``<preset>-seed<seed>-traffic<t>/``, after seed's own folder) through a temporary folder
that is renamed into place only when complete, so an interrupted run never leaves a folder that
looks finished. The folder's manifest records a fingerprint of the generator's code and SUMO's
version; a folder from other code is regenerated, not trusted. Reading is LOKI's own reader.

Concurrency: checking, generating and reading a preset (up to its sample-cache entry) hold one
inter-process lock per preset folder (``cache_dir/.locks/synth-<preset>-seed<seed>.lock``). A second
process (a ``launcher=joblib`` sweep from an empty cache, a second terminal) waits, then uses the
first one's folder; a folder is only replaced (stale generator code) while nobody else reads it.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import shutil
import tempfile
from importlib.metadata import version
from pathlib import Path
from typing import Any, Mapping, Sequence

from loki_exp.data.batch import SceneSample
from loki_exp.data.cache import interprocess_lock, lock_path
from loki_exp.data.loki import LokiSource
from loki_exp.data.schema import SPLITS
from loki_exp.data.sumo.generate import MANIFEST, generate
from loki_exp.data.sumo.presets import get_preset
from loki_exp.data.windows import WindowConfig

log = logging.getLogger(__name__)


def generator_fingerprint() -> str:
    """Hash of the generator's sources and the SUMO version: changes whenever the output could.

    This module only finds, generates and reads the folder, so its own source is left out: a
    change to how presets are loaded does not make every user regenerate them.
    """
    digest = hashlib.sha256(f"eclipse-sumo {version('eclipse-sumo')}".encode())
    for path in sorted(p for p in Path(__file__).parent.glob("*.py") if p.name != Path(__file__).name):
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def preset_folder(preset: str, seed: int, cache_dir: str | Path, traffic_seed: int | None = None) -> Path:
    """``cache_dir/synth/<preset>-seed<seed>[-traffic<t>]``: where a preset is generated."""
    traffic = "" if traffic_seed is None else f"-traffic{traffic_seed}"
    return Path(cache_dir) / "synth" / f"{preset}-seed{seed}{traffic}"


def preset_lock(preset: str, seed: int, cache_dir: str | Path, traffic_seed: int | None = None):
    """The inter-process lock of one preset folder (held while it is checked, generated or read)."""
    folder = preset_folder(preset, seed, cache_dir, traffic_seed)
    return interprocess_lock(lock_path(cache_dir, f"synth-{folder.name}"), f"the SUMO preset {folder}")


def ensure_generated(preset: str, seed: int, cache_dir: str | Path, jobs: int = 1,
                     traffic_seed: int | None = None) -> Path:
    """The folder of ``preset``/``seed`` (or of its traffic draw ``traffic_seed``) under ``cache_dir``,
    generated first if missing or stale (under the folder's inter-process lock)."""
    get_preset(preset)  # unknown names fail before any work
    with preset_lock(preset, seed, cache_dir, traffic_seed):
        return _ensure_generated_locked(preset, seed, cache_dir, jobs, traffic_seed)


def network_specs(preset: str, seed: int, cache_dir: str | Path, jobs: int = 1) -> list[dict]:
    """The network specs that seed's own folder was generated on (generating it first if needed)."""
    manifest = ensure_generated(preset, seed, cache_dir, jobs) / MANIFEST
    return [network["spec"] for network in json.loads(manifest.read_text())["networks"]]


def _ensure_generated_locked(preset: str, seed: int, cache_dir: str | Path, jobs: int,
                             traffic_seed: int | None = None) -> Path:
    final = preset_folder(preset, seed, cache_dir, traffic_seed)
    base = final.parent
    fingerprint = generator_fingerprint()
    manifest = final / MANIFEST
    if manifest.is_file():
        try:
            if json.loads(manifest.read_text()).get("generator") == fingerprint:
                return final
        except json.JSONDecodeError:
            pass
        log.warning("%s was written by other generator code; regenerating it", final)
    elif final.exists():
        log.warning("%s has no manifest (not written by this generator); regenerating it", final)
    base.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{final.name}-", dir=base))
    try:
        if traffic_seed is None:
            log.info("generating the SUMO benchmark preset %r (seed %d) into %s", preset, seed, final)
            generate(preset, tmp / "data", seed, jobs)
        else:
            # seed's folder has its own lock; taken after this one, never the other way round
            specs = network_specs(preset, seed, cache_dir, jobs)
            log.info("generating traffic draw %d on the networks of preset %r (seed %d) into %s", traffic_seed,
                     preset, seed, final)
            generate(preset, tmp / "data", seed, jobs, traffic_seed=traffic_seed, networks=specs)
        data = tmp / "data"
        record = json.loads((data / MANIFEST).read_text())
        record["generator"] = fingerprint
        (data / MANIFEST).write_text(json.dumps(record, indent=1) + "\n")
        if final.exists():
            stale = base / f".stale-{final.name}-{os.getpid()}"
            final.rename(stale)
            shutil.rmtree(stale)
        data.rename(final)  # atomic on one file system: the folder appears complete or not at all
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return final


def _distinct_seeds(name: str, seeds: Sequence[int], excluded: int | None, what: str) -> list[int]:
    """``seeds`` as ints; ValueError unless they are distinct and leave out ``excluded`` (``what`` it is)."""
    seeds = [int(s) for s in seeds]
    if excluded in seeds or len(set(seeds)) < len(seeds):
        raise ValueError(f"{name}={seeds} must be distinct and exclude {what}")
    return seeds


class SynthSource:
    """SampleSource of the SUMO-generated LOKI-format benchmark (``conf/data/synth.yaml``).

    ``extra_train_seeds``: more simulations of the same preset (other networks and traffic, one
    per seed) whose every scenario joins the training split, so the training set grows while
    validation and test stay those of ``seed``. ``extra_train_traffic_seeds``: the same with traffic
    draws on seed's own networks (more traffic on the roads validation and test are on, the way a
    larger LOKI would have more drives through the same town). ``traffic_seed``: read a traffic draw on seed's
    networks instead of seed's own scenarios (``python -m loki_exp.evaluate --stage heldout_traffic``
    scores a run on one: new traffic on the roads it trained on).
    """

    def __init__(self, preset: str, seed: int, cache_dir: str | Path | None,
                 windows: WindowConfig | Mapping[str, Any], jobs: int = 1, read_jobs: int = 2,
                 extra_train_seeds: Sequence[int] = (), traffic_seed: int | None = None,
                 extra_train_traffic_seeds: Sequence[int] = ()) -> None:
        if cache_dir is None:
            raise ValueError("SynthSource needs a cache_dir to generate its preset into (paths.cache_dir)")
        extra_train_seeds = _distinct_seeds(
            "extra_train_seeds", extra_train_seeds, seed,
            f"the evaluated preset's seed {seed}: its validation and test scenarios would be trained on")
        extra_train_traffic_seeds = _distinct_seeds(
            "extra_train_traffic_seeds", extra_train_traffic_seeds, traffic_seed,
            f"the traffic draw read as this source's own scenarios ({traffic_seed})")
        self.preset, self.seed, self.cache_dir, self.jobs = preset, seed, Path(cache_dir), jobs
        self.traffic_seed = None if traffic_seed is None else int(traffic_seed)
        self.windows, self.read_jobs = windows, read_jobs
        self.extra_train = [SynthSource(preset, s, cache_dir, windows, jobs, read_jobs) for s in extra_train_seeds]
        self.extra_train += [SynthSource(preset, seed, cache_dir, windows, jobs, read_jobs, traffic_seed=t)
                             for t in extra_train_traffic_seeds]
        self._source: LokiSource | None = None

    @property
    def name(self) -> str:
        """``seed S`` or ``seed S, traffic T``: which simulation this source reads, for log lines."""
        return f"seed {self.seed}" + ("" if self.traffic_seed is None else f", traffic {self.traffic_seed}")

    @property
    def root(self) -> Path:
        """The generated folder (generating it on first access)."""
        return ensure_generated(self.preset, self.seed, self.cache_dir, self.jobs, self.traffic_seed)

    def load(self, split: str) -> list[SceneSample]:
        """Samples of ``split`` (for ``train``, with every split of the extra training seeds)."""
        samples = self._load_own(split)
        if split != "train" or not self.extra_train:
            return samples
        extra = [sample for source in self.extra_train for part in SPLITS for sample in source.load(part)]
        log.info("training split: %d windows of seed %d and %d of the extra training simulations %s", len(samples),
                 self.seed, len(extra), [source.name for source in self.extra_train])
        return samples + extra

    def _load_own(self, split: str) -> list[SceneSample]:
        """Samples of ``split`` of this seed; the preset's lock is held until they are in memory, so
        no other process can replace the folder while its files are fingerprinted or read."""
        if self._source is None:
            get_preset(self.preset)
            with preset_lock(self.preset, self.seed, self.cache_dir, self.traffic_seed):
                root = _ensure_generated_locked(self.preset, self.seed, self.cache_dir, self.jobs, self.traffic_seed)
                source = LokiSource(root, self.windows, self.cache_dir, read_jobs=self.read_jobs)
                source.load(split)  # every split is read (or built) at once, inside the lock
            self._source = source
        return self._source.load(split)
