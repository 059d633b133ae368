"""The system hands sample probabilities to the metrics and rejects ones that are no distribution."""

from __future__ import annotations

from typing import Callable

import pytest
import torch
from torch import Tensor

from loki_exp.data.batch import Forecast
from loki_exp.metrics import sample_errors, scored_agents
from loki_exp.system import ForecastSystem
from scenes import make_batch
from tiny_model import TinyModel


def system_with_probabilities(prob_of: Callable[[int, int], Tensor]) -> ForecastSystem:
    """A TinyModel system whose forecasts carry ``prob_of(num_samples, num_agents)``."""
    system = ForecastSystem(TinyModel(), horizon=25, num_samples=(1, 3))
    plain = system.model.predict

    def predict(batch, n: int) -> Forecast:
        forecast = plain(batch, n)
        forecast.sample_prob = prob_of(n, batch.num_agents)
        return forecast

    system.model.predict = predict
    return system


def test_brier_min_fde_uses_the_forecast_sample_probabilities() -> None:
    batch = make_batch()
    prob = lambda n, a: torch.ones(n, a) if n == 1 else torch.tensor([0.6, 0.3, 0.1])[:, None].expand(n, a)
    system = system_with_probabilities(prob)
    torch.manual_seed(1)
    system.validation_step(batch, 0)
    torch.manual_seed(1)
    forecast = system.model.predict(batch, 3)  # the same samples (the loss and N = 1 draw nothing)
    _, fde = sample_errors(forecast.traj, batch.fut_pos, batch.fut_valid)
    min_fde, chosen = fde.min(0)
    scored = scored_agents(batch)
    expected = (min_fde + (1 - torch.tensor([0.6, 0.3, 0.1])[chosen]) ** 2)[scored].mean()
    got = system.metrics["val_N3"].results()
    assert got["brier_minFDE/all"].item() == pytest.approx(expected.item(), rel=1e-5)
    assert got["brier_minFDE/all"].item() > got["minFDE/all"].item()
    assert system.metrics["val_N1"].results()["brier_minFDE/all"].item() == pytest.approx(
        system.metrics["val_N1"].results()["FDE/all"].item())  # one sample: p = 1


@pytest.mark.parametrize(
    ("prob_of", "message"),
    [
        (lambda n, a: torch.full((n, a + 1), 1.0 / n), r"sample_prob of shape \(1, 13\), expected \(1, 12\)"),
        (lambda n, a: torch.full((n, a), 0.5), "sample_prob that is not a distribution over the samples"),
        (lambda n, a: torch.tensor([2.0, -1.0, 0.0])[:n, None].expand(n, a) if n > 1 else torch.ones(n, a),
         "not a distribution"),
    ],
)
def test_sample_probabilities_that_are_no_distribution_are_reported(
    prob_of: Callable[[int, int], Tensor], message: str
) -> None:
    system = system_with_probabilities(prob_of)
    with pytest.raises(ValueError, match=message):
        system.validation_step(make_batch(), 0)
