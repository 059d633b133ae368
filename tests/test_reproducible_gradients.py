"""Gradients are bit-identical from run to run on a multi-threaded CPU (the S-GAN resume drift).

``x[index]`` with repeated indices accumulates its gradient with parallel atomic adds on several
CPU threads, so the order of the additions, and the last bits of the weights, changed from run to
run: S-GAN resumed from a checkpoint ended 6.7e-8 away from the uninterrupted run. The models
gather rows with :func:`loki_exp.models.layers.rows` (``index_select``, an ordered backward).
"""

from __future__ import annotations

import pytest
import torch
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate

from loki_exp.models.layers import rows
from scenes import make_batch
from test_main import CONF


@pytest.fixture
def two_threads():
    before = torch.get_num_threads()
    torch.set_num_threads(2)
    yield
    torch.set_num_threads(before)


def _grad_digests(fn, inputs, repeats: int) -> set[bytes]:
    digests = set()
    for _ in range(repeats):
        for tensor in inputs:
            tensor.grad = None
        torch.manual_seed(1)
        fn().backward()
        digests.add(b"".join(t.grad.numpy().tobytes() for t in inputs))
    return digests


def test_rows_backward_is_reproducible_and_equals_plain_indexing(two_threads) -> None:
    generator = torch.Generator().manual_seed(0)
    x = torch.randn(300, 64, generator=generator, requires_grad=True)
    index = torch.randint(0, 300, (30000,), generator=generator)
    weight = torch.randn(30000, 64, generator=generator)
    assert len(_grad_digests(lambda: (rows(x, index) * weight).sum(), [x], 8)) == 1
    assert torch.equal(rows(x, index), x[index])
    x.grad = None
    (x[index] * weight).sum().backward()
    plain = x.grad.clone()
    x.grad = None
    (rows(x, index) * weight).sum().backward()
    assert torch.allclose(plain, x.grad, rtol=0, atol=1e-4)  # the same gradient up to the order of additions


def test_pecnet_gradients_are_bit_identical_across_repeats(two_threads) -> None:
    """PECNet's social pooling gathers rows of every pair; with ``x[index]`` this differed within 3
    repeats (S-GAN and the other baselines are checked end to end by the slow resume tests)."""
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose("config", overrides=["model=pecnet"])
    torch.manual_seed(0)
    model = instantiate(cfg.model)
    batch = make_batch(0, num_scenes=3, num_agents=24)
    params = [p for p in model.parameters() if p.requires_grad]
    distinct = len(_grad_digests(lambda: model.loss(batch)["total"], params, 3))
    assert distinct == 1, f"{distinct} different gradients from 3 identical backward passes"


def test_loki_gradients_are_bit_identical_across_repeats(two_threads) -> None:
    """LOKI's decoder gathers edge ends, intention rows and frames at every step (``rows`` too)."""
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose("config", overrides=["+experiment=ours_ic_sg"])
    torch.manual_seed(0)
    model = instantiate(cfg.model)
    batch = make_batch(0, num_scenes=3, num_agents=24)
    model.train()
    params = [p for p in model.parameters() if p.requires_grad]
    distinct = len(_grad_digests(lambda: model.loss(batch)["total"], params, 3))
    assert distinct == 1, f"{distinct} different gradients from 3 identical backward passes"
