"""``data=loki``: a LOKI-format folder as a SampleSource (read, split by scenario, window, cache).

:class:`LokiSource` is what :class:`~loki_exp.data.datamodule.SceneDataModule` is given for the
real release (``conf/data/loki.yaml``) and, through :class:`~loki_exp.data.sumo.source.SynthSource`,
for the SUMO benchmark. Splits are a seeded scenario split unless a split file names them.
"""

from __future__ import annotations

import hashlib
import json
import logging
from dataclasses import asdict
from pathlib import Path
from typing import Any, Mapping

from loki_exp.data.batch import SceneSample
from loki_exp.data.cache import cached, file_fingerprints, tree_fingerprint
from loki_exp.data.errors import DataFormatError, read_utf8
from loki_exp.data.loki.layout import scenario_dirs
from loki_exp.data.loki.reader import load_scenes
from loki_exp.data.packed import pack, unpack
from loki_exp.data.schema import SPLITS
from loki_exp.data.windows import WindowConfig, build_samples, split_scenarios

log = logging.getLogger(__name__)


def _line_of_name(text: str, name: str, occurrence: int = 1) -> int | None:
    """1-based line of the ``occurrence``-th ``"name"`` in a JSON text (to point at a split entry)."""
    pos = -1
    for _ in range(occurrence):
        pos = text.find(json.dumps(name), pos + 1)
        if pos < 0:
            return None
    return text.count("\n", 0, pos) + 1


def read_split_file(path: Path, scenarios: list[str]) -> dict[str, list[str]]:
    """A JSON ``{"train": [...], "val": [...], "test": [...]}`` of scenario names, checked against the root."""
    expected = 'JSON {"train": [...], "val": [...], "test": [...]}'
    if not path.is_file():
        raise DataFormatError(path, None, "file is missing", f"a split file, {expected}")
    text = read_utf8(path)
    try:
        data = json.loads(text)
    except json.JSONDecodeError as err:
        raise DataFormatError(path, err.lineno, f"invalid JSON ({err.msg})", expected) from None
    if not isinstance(data, dict) or set(data) != set(SPLITS) or not all(isinstance(v, list) for v in data.values()):
        found = f"keys {sorted(data)}" if isinstance(data, dict) else f"a JSON {type(data).__name__}"
        if isinstance(data, dict) and set(data) == set(SPLITS):
            bad = next(k for k in SPLITS if not isinstance(data[k], list))
            found = f"{bad} = {data[bad]!r} (not a list)"
        raise DataFormatError(path, 1, found, f"an object with lists under exactly {SPLITS}")
    known, seen = set(scenarios), {}
    for split in SPLITS:
        for name in data[split]:
            if name not in known:
                raise DataFormatError(path, _line_of_name(text, str(name)), f"scenario {name!r} in {split}",
                                      "scenarios of the data root")
            if name in seen:
                raise DataFormatError(path, _line_of_name(text, name, 2), f"scenario {name!r} in {seen[name]} and "
                                      f"{split}" if seen[name] != split else f"scenario {name!r} twice in {split}",
                                      "disjoint splits, each scenario once")
            seen[name] = split
    unused = known - set(seen)
    if unused:
        log.info("split file %s leaves %d scenarios of the root unused", path, len(unused))
    return {split: list(data[split]) for split in SPLITS}


class LokiSource:
    """SampleSource of a LOKI-format folder: read, split by scenario, window, cache (all splits at once)."""

    def __init__(
        self,
        root: str | Path,
        windows: WindowConfig | Mapping[str, Any],
        cache_dir: str | Path | None,
        split_file: str | Path | None = None,
        read_jobs: int = 2,
    ) -> None:
        self.root = Path(root)
        self.read_jobs = read_jobs  # processes reading scenarios on a cache miss (same samples for any value)
        self.windows = windows if isinstance(windows, WindowConfig) else WindowConfig.from_mapping(windows)
        self.cache_dir = None if cache_dir is None else Path(cache_dir)
        self.split_file = None if split_file is None else Path(split_file)
        self._samples: dict[str, list[SceneSample]] | None = None

    def load(self, split: str) -> list[SceneSample]:
        if split not in SPLITS:
            raise ValueError(f"unknown split {split!r}; expected one of {SPLITS}")
        if self._samples is None:
            self._samples = self._load_all()
        return self._samples[split]

    def _load_all(self) -> dict[str, list[SceneSample]]:
        if self.cache_dir is None:
            return self._build()
        root = self.root.resolve()
        key = {
            "source": "loki",
            "root": str(root),
            "files": tree_fingerprint(scenario_dirs(self.root)),
            "split_file_fingerprint": file_fingerprints([self.split_file] if self.split_file is not None else []),
            "windows": asdict(self.windows),
            "split_file": None if self.split_file is None else str(self.split_file.resolve()),
        }
        name = f"loki-{root.name}-{hashlib.sha256(str(root).encode()).hexdigest()[:8]}"
        packed = cached(key, lambda: {split: pack(samples) for split, samples in self._build().items()},
                        self.cache_dir, name=name)
        return {split: unpack(columns) for split, columns in packed.items()}

    def _build(self) -> dict[str, list[SceneSample]]:
        tables = load_scenes(self.root, self.read_jobs)
        names = sorted(tables.frames["scenario"].unique())
        if self.split_file is not None:
            splits = read_split_file(self.split_file, names)
        else:
            splits = split_scenarios(names, self.windows)
        return {
            split: build_samples(tables.tracks, tables.road_points, self.windows, scenarios=members, label=split)
            for split, members in splits.items()
        }
