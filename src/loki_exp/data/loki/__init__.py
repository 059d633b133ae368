"""LOKI-format folders (the real release and the SUMO benchmark), one job a module:

* :mod:`.geometry` - the pose convention (``rotation_zyx``, ``boxes_to_world``);
* :mod:`.layout` - which folders and per-frame files a root holds (``scenario_dirs``);
* :mod:`.reader` - files -> world-frame tables (``load_scenes`` -> :class:`LokiTables`);
* :mod:`.source` - tables -> cached sample splits (:class:`LokiSource`, ``read_split_file``).

The names below are the package's public face, so ``from loki_exp.data.loki import load_scenes``
reads as before.
"""

from loki_exp.data.loki.geometry import boxes_to_world, rotation_zyx
from loki_exp.data.loki.layout import SCENARIO_RE, scenario_dirs, scenario_frame_files
from loki_exp.data.loki.reader import LokiTables, load_scenes, load_tracks
from loki_exp.data.loki.source import SPLITS, LokiSource, read_split_file

__all__ = [
    "SCENARIO_RE", "SPLITS", "LokiSource", "LokiTables", "boxes_to_world", "load_scenes", "load_tracks",
    "read_split_file", "rotation_zyx", "scenario_dirs", "scenario_frame_files",
]
