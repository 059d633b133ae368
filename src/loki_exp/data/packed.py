"""Samples stored column by column: the sample cache's form of a split (a list of SceneSample).

Pickled one by one, a LOKI-scale split (15,355 windows x 16 arrays) makes a warm load spend most of
its time creating 245,000 small arrays. Packed, each field of a split is one array (the samples'
rows concatenated; integers, and floats that hold only small integers such as the lane flags, in
the smallest integer dtype that holds them), and :func:`unpack` gives every sample views of it in
the dtypes :class:`~loki_exp.data.batch.SceneSample` documents: the samples are equal, field by
field and dtype by dtype, to those packed.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from loki_exp.data.batch import SceneSample

ARRAY_FIELDS: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(SceneSample) if f.type.startswith("np.ndarray"))
#: Arrays with one row per road node; the others have one per agent.
ROAD_FIELDS: tuple[str, ...] = ("road_pos",)
#: Arrays a sample may leave None.
OPTIONAL_FIELDS: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(SceneSample)
                                         if f.type.startswith("np.ndarray") and "None" in f.type)
OTHER_FIELDS: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(SceneSample) if f.name not in ARRAY_FIELDS)
_SMALL_INTS = (np.int8, np.int16, np.int32)


@dataclass
class PackedSamples:
    """A split's samples: ``columns[field]`` the rows of every sample (stored dtype), ``dtypes`` each
    field's dtype in a sample, the agents and road nodes per sample, the other fields per sample,
    and which samples had an optional array (the others had None)."""

    columns: dict[str, np.ndarray]
    dtypes: dict[str, np.dtype]
    agent_counts: np.ndarray
    road_counts: np.ndarray
    others: dict[str, list[Any]]
    present: dict[str, np.ndarray]

    def __len__(self) -> int:
        return len(self.agent_counts)


def compact(values: np.ndarray) -> np.ndarray:
    """``values`` in the smallest integer dtype that holds every value exactly (itself if none does)."""
    if values.size == 0 or values.dtype.kind not in "iuf":
        return values
    low, high = values.min(), values.max()
    for dtype in _SMALL_INTS:
        info = np.iinfo(dtype)
        if np.dtype(dtype).itemsize >= values.dtype.itemsize:
            break
        if info.min <= low and high <= info.max:  # NaN fails both comparisons
            small = values.astype(dtype)
            return small if np.array_equal(small.astype(values.dtype), values) else values
    return values


def pack(samples: Sequence[SceneSample]) -> PackedSamples:
    """The samples as columns (see the module docstring)."""
    agents = np.array([s.num_agents for s in samples], dtype=np.int64)
    roads = np.array([s.road_pos.shape[0] for s in samples], dtype=np.int64)
    present = {name: np.array([getattr(s, name) is not None for s in samples], dtype=bool) for name in OPTIONAL_FIELDS}
    columns, dtypes = {}, {}
    for name in ARRAY_FIELDS:
        arrays = [getattr(s, name) for s in samples if getattr(s, name) is not None]
        if not arrays:
            continue
        dtypes[name] = arrays[0].dtype
        if any(a.dtype != dtypes[name] for a in arrays):
            raise ValueError(f"pack: samples disagree on the dtype of {name}: {sorted({str(a.dtype) for a in arrays})}")
        columns[name] = compact(np.concatenate(arrays))
    others = {name: [getattr(s, name) for s in samples] for name in OTHER_FIELDS}
    return PackedSamples(columns, dtypes, agents, roads, others, present)


def unpack(packed: PackedSamples) -> list[SceneSample]:
    """The samples back, each array a view of its field's column in the sample's dtype."""
    full = {name: column.astype(packed.dtypes[name], copy=False) for name, column in packed.columns.items()}
    bounds, present = {}, {}
    for name in ARRAY_FIELDS:  # row bounds of each sample in the column (absent samples have no rows)
        present[name] = packed.present.get(name, np.ones(len(packed), dtype=bool))
        counts = np.where(present[name], packed.road_counts if name in ROAD_FIELDS else packed.agent_counts, 0)
        bounds[name] = np.concatenate([[0], np.cumsum(counts)]).tolist()
    samples = []
    for i in range(len(packed)):
        arrays = {name: full[name][bounds[name][i]:bounds[name][i + 1]] if present[name][i] else None
                  for name in ARRAY_FIELDS}
        samples.append(SceneSample(**arrays, **{name: values[i] for name, values in packed.others.items()}))
    return samples
