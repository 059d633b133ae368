"""Packed samples (the sample cache's form of a split) unpack to equal samples, dtype by dtype."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from loki_exp.data.packed import ARRAY_FIELDS, compact, pack, unpack
from scenes import make_scene


def assert_same_samples(a, b) -> None:
    assert len(a) == len(b)
    for x, y in zip(a, b):
        for field in dataclasses.fields(x):
            u, v = getattr(x, field.name), getattr(y, field.name)
            if isinstance(u, np.ndarray):
                assert v.dtype == u.dtype and v.shape == u.shape, field.name
                np.testing.assert_array_equal(v, u, err_msg=field.name)
            else:
                assert v == u, field.name


def test_unpack_gives_back_every_field_and_dtype() -> None:
    rng = np.random.default_rng(0)
    samples = [make_scene(rng, num_agents=n, num_roads=r, scenario=f"s{i}")
               for i, (n, r) in enumerate([(3, 2), (1, 0), (5, 4)])]
    samples = [dataclasses.replace(s, last_heading=rng.normal(size=s.num_agents).astype(np.float32)) for s in samples]
    samples[1] = dataclasses.replace(samples[1], last_heading=None)  # an optional array absent
    packed = pack(samples)
    assert set(packed.columns) == set(ARRAY_FIELDS)
    assert packed.columns["obs_pos"].shape[0] == 9 and packed.columns["road_pos"].shape[0] == 6
    unpacked = unpack(packed)
    assert_same_samples(samples, unpacked)
    assert unpacked[1].last_heading is None
    assert unpacked[0].obs_pos.base is unpacked[2].obs_pos.base is not None  # views of one column


@pytest.mark.parametrize("values,dtype", [
    (np.array([0, 7, -3], dtype=np.int64), np.int8),
    (np.array([0, 300], dtype=np.int64), np.int16),
    (np.array([-1.0, 0.0, 1.0], dtype=np.float32), np.int8),  # lane flags
    (np.array([0.5, 1.0], dtype=np.float32), np.float32),  # not integers: kept
    (np.array([np.nan, 1.0], dtype=np.float32), np.float32),
    (np.array([True, False]), np.bool_),
])
def test_compact_picks_the_smallest_exact_integer_dtype(values, dtype) -> None:
    small = compact(values)
    assert small.dtype == dtype
    np.testing.assert_array_equal(small.astype(values.dtype), values)
