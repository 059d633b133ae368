"""Where a LOKI-format folder keeps its files: ``root/scenario_NNN`` and the per-frame files inside.

Both layouts are accepted: flat as released, or the ``label/ odometry/`` sub-folders of the official
page. Every check raises :class:`~loki_exp.data.errors.DataFormatError` naming the file.
"""

from __future__ import annotations

import fnmatch
import logging
import os
import re
from pathlib import Path

from loki_exp.data.errors import DataFormatError
from loki_exp.data.loki_format import SUFFIX_PER_FRAME, parse_frame_suffix

log = logging.getLogger(__name__)

SCENARIO_RE = re.compile(r"scenario_\d{3,}")
#: Where each per-frame file kind may sit inside a scenario folder: flat, or the page's sub-folder.
SUBFOLDERS: dict[str, tuple[str, ...]] = {"label3d": ("", "label"), "label2d": ("", "label"), "odom": ("", "odometry")}
FILE_PATTERNS: dict[str, str] = {"label3d": "label3d_*.txt", "label2d": "label2d_*.json", "odom": "odom_*.txt"}


def scenario_dirs(root: str | Path) -> list[Path]:
    """The ``scenario_NNN`` folders of a root, sorted; a missing root or none found raises."""
    root = Path(root)
    if not root.is_dir():
        raise DataFormatError(root, None, "no such folder", "a folder of scenario_NNN sub-folders")
    found = sorted(p for p in root.iterdir() if p.is_dir() and SCENARIO_RE.fullmatch(p.name))
    if not found:
        raise DataFormatError(root, None, "no scenario_NNN folders", "a folder of scenario_NNN sub-folders")
    others = [p.name for p in root.iterdir() if p not in found]
    if others:
        log.info("%s: %d entries that are not scenario_NNN folders ignored (e.g. %s)", root, len(others), others[0])
    return found


def scenario_frame_files(scenario_dir: Path) -> dict[int, dict[str, Path]]:
    """suffix -> {kind: path} for label3d, label2d and odom; every kind must exist for every frame.

    Suffixes must be even, 4-digit and step by 2 with no gap (the release has none; a gap would
    silently break the 8 s windows).
    """
    files: dict[str, dict[int, Path]] = {kind: {} for kind in FILE_PATTERNS}
    listings: dict[str, list[str]] = {}  # each folder listed once, for every kind
    for kind, pattern in FILE_PATTERNS.items():
        for sub in SUBFOLDERS[kind]:
            folder = scenario_dir / sub if sub else scenario_dir
            if sub not in listings:
                listings[sub] = sorted(os.listdir(folder)) if folder.is_dir() else []
            for path in (folder / name for name in fnmatch.filter(listings[sub], pattern)):
                suffix = parse_frame_suffix(path, kind)
                if suffix in files[kind]:
                    raise DataFormatError(path, None, f"a second {kind} file for frame {suffix:04d} "
                                          f"(also {files[kind][suffix]})", "one file per frame (flat or sub-folder layout)")
                files[kind][suffix] = path
    suffixes = sorted(files["label3d"])
    if not suffixes:
        raise DataFormatError(scenario_dir, None, "no label3d_XXXX.txt files",
                              "a scenario folder with label3d, label2d and odom files per frame")
    for kind in ("label2d", "odom"):
        for suffix in suffixes:
            if suffix not in files[kind]:
                name = f"{kind}_{suffix:04d}.{'json' if kind == 'label2d' else 'txt'}"
                raise DataFormatError(scenario_dir / name, None, "file is missing",
                                      f"a {kind} file for every label3d frame")
        orphans = sorted(set(files[kind]) - set(suffixes))
        if orphans:
            raise DataFormatError(files[kind][orphans[0]], None, f"a {kind} file without label3d_{orphans[0]:04d}.txt",
                                  "a label3d file for every frame")
    for before, after in zip(suffixes, suffixes[1:]):
        if after - before != SUFFIX_PER_FRAME:
            raise DataFormatError(files["label3d"][after], None, f"frame suffix {after:04d} right after {before:04d}",
                                  "suffixes stepping by 2 with no gap")
    return {s: {kind: files[kind][s] for kind in FILE_PATTERNS} for s in suffixes}

