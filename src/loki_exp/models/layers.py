"""Building blocks shared by the models (LOKI, PECNet, ...).

The supplement writes every sub-network as a table of ``Linear``/``ReLU`` rows
(e.g. ``encoder_destination``: Linear 2→8, ReLU, Linear 8→16, ReLU, Linear 16→16); :func:`mlp`
builds exactly that stack from the list of widths, so a model's code can quote the table.
"""

from __future__ import annotations

import functools
from typing import Sequence

import torch
from torch import Tensor, nn


@functools.cache
def cpu_bernoulli_is_uniform_draws() -> bool:
    """Whether this build's CPU ``bernoulli_(p)`` keeps exactly where a float64 ``torch.rand`` draw is < p.

    Torch's generic CPU kernel does that (a 53-bit uniform from the mt19937 generator per element,
    compared with p), but one element at a time at ~9 ns; ``torch.rand`` draws the same numbers
    ~2x faster. Builds with MKL take MKL's own generator on Intel CPUs instead, so this is checked
    once per process, on a private generator (the global random stream is not touched): masks and
    the generator's state afterwards must both agree.
    """
    generator = torch.Generator().manual_seed(0)
    reference = torch.empty(1000).bernoulli_(0.7, generator=generator)
    reference_next = torch.rand(4, generator=generator)
    generator.manual_seed(0)
    drawn = (torch.rand(1000, dtype=torch.float64, generator=generator) < 0.7).float()
    return torch.equal(reference, drawn) and torch.equal(reference_next, torch.rand(4, generator=generator))


class BernoulliDropout(nn.Dropout):
    """``nn.Dropout`` with the same masks, outputs and gradients, drawn ~2x faster on CPU.

    Torch's CPU dropout is ``x * (bernoulli_(1 - p) / (1 - p))``; where
    :func:`cpu_bernoulli_is_uniform_draws` holds, the Bernoulli mask is drawn as float64 uniforms
    compared with 1 - p (the same draws from the same generator), and the rest is the same ops, so
    a fixed seed gives bit-identical runs either way. Anywhere else (another device, a
    non-contiguous input, MKL's generator) it is ``nn.Dropout`` itself. Why: the intention heads'
    masks were ~10 % of a LOKI training step (``benchmarks/op_times.py``).
    """

    def forward(self, x: Tensor) -> Tensor:
        if not self.training or self.p == 0.0:
            return x
        if (self.p == 1.0 or self.inplace or x.device.type != "cpu" or not x.is_contiguous()
                or not cpu_bernoulli_is_uniform_draws()):
            return super().forward(x)
        keep = 1.0 - self.p
        noise = (torch.rand(x.shape, dtype=torch.float64) < keep).to(x.dtype).div_(keep)
        return x * noise


class UniformMaskDropout(nn.Dropout):
    """``nn.Dropout`` whose keep-mask thresholds uniform draws (keep where u >= p), scaled by 1 / (1 - p).

    The same regulariser in distribution, but a different random stream. Why: one float32 draw
    an element (~3 ns, one thread whatever the thread count) against the two 32-bit draws of the
    float64 uniform that torch's Bernoulli masks need (:class:`BernoulliDropout`, ~6 ns); in a LOKI
    training step the intention heads' 100 masks were ~10 % of the step (``benchmarks/op_times.py``;
    docs/loki_model_choices.md, "Dropout masks", has the measured figures).
    """

    def forward(self, x: Tensor) -> Tensor:
        if not self.training or self.p == 0.0:
            return x
        keep = torch.rand_like(x).ge_(self.p).mul_(1.0 / (1.0 - self.p))
        return x * keep


#: ``mlp``'s ``dropout_masks`` choices: torch's Bernoulli masks, or thresholded uniform draws.
DROPOUT_MASKS: dict[str, type[nn.Dropout]] = {"bernoulli": BernoulliDropout, "uniform": UniformMaskDropout}


def mlp(
    sizes: Sequence[int],
    activation: type[nn.Module] = nn.ReLU,
    final_activation: bool = False,
    dropout: float = 0.0,
    dropout_masks: str = "bernoulli",
) -> nn.Sequential:
    """``Linear(s0, s1), act, Linear(s1, s2), act, ..., Linear(s_{n-1}, s_n)``.

    ``sizes`` lists the input width then every layer's output width (at least two entries). The
    last Linear has no activation unless ``final_activation`` (the tables end on a bare Linear).
    ``dropout`` > 0 puts a ``Dropout(dropout)`` after every hidden activation (a regulariser the
    tables do not list; off by default, so the stack is exactly the table's), its masks drawn as
    ``dropout_masks`` says (:data:`DROPOUT_MASKS`). A ReLU works in place:
    the Linear output it overwrites is needed by nothing else (a Linear's backward reads its input),
    so each hidden layer allocates one tensor instead of two, with the same numbers.
    """
    sizes = [int(s) for s in sizes]
    if len(sizes) < 2 or any(s <= 0 for s in sizes):
        raise ValueError(f"mlp needs at least two positive widths (input, output), got {sizes}")
    if not 0.0 <= dropout < 1.0:
        raise ValueError(f"mlp dropout must be in [0, 1), got {dropout}")
    if dropout_masks not in DROPOUT_MASKS:
        raise ValueError(f"mlp dropout_masks={dropout_masks!r}; expected one of {sorted(DROPOUT_MASKS)}")
    layers: list[nn.Module] = []
    for i, (width_in, width_out) in enumerate(zip(sizes[:-1], sizes[1:])):
        layers.append(nn.Linear(width_in, width_out))
        hidden = i < len(sizes) - 2
        if hidden or final_activation:
            layers.append(activation(inplace=True) if activation is nn.ReLU else activation())
        if hidden and dropout:
            layers.append(DROPOUT_MASKS[dropout_masks](dropout))
    return nn.Sequential(*layers)


def rows(x: Tensor, index: Tensor) -> Tensor:
    """``x[index]`` for a long ``index`` with repeats (edge endpoints, scene ids), reproducibly.

    The backward of ``x[index]`` accumulates the gradient with parallel atomic adds on a
    multi-threaded CPU, so two identical runs (or a resumed run and an uninterrupted one) drift
    apart by rounding (S-GAN: 7e-8 after one epoch on 2 threads). ``index_select``'s backward is an
    ordered ``index_add``: bit-identical on every run.
    """
    return x.index_select(0, index)
