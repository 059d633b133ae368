"""The trivial reference every result is read against: constant velocity + action persistence.

Beyond the paper. A model that learns nothing must be beaten before a table means anything, so
this predictor runs through the same :class:`~loki_exp.system.ForecastSystem`, metrics and
``metrics.json`` as every learned model and appears as a reference row of Tables 2 and 3.

* **Trajectory**: the last observed position extrapolated with the velocity averaged over the
  last ``k`` observed backward differences (``k_vehicle`` for vehicles, ``k_pedestrian`` for
  pedestrians; a difference counts only where both of its frames are observed). Averaging filters
  the label noise of slow agents (pedestrians: k = 5 is best on validation) and lags the turns of
  fast ones (vehicles: k = 1). All K samples are that one forecast: the reference is unimodal.
* **Intention**: the agent's last observed action (own-type vocabulary) is predicted for every
  future step; agents with no known observed action are predicted ``Moving``.

Nothing is trained (no parameters): the pipeline validates and tests it without fitting.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor

from loki_exp.data import schema
from loki_exp.data.batch import Forecast, SceneBatch
from loki_exp.models.base import ForecastModel

#: Logit of the persisted class (the others get 0): a one-hot that survives any softmax.
PERSISTED_LOGIT = 10.0


class ConstantVelocity(ForecastModel):
    """Constant-velocity extrapolation (mean of the last ``k`` velocities) with action persistence."""

    def __init__(self, k_vehicle: int = 1, k_pedestrian: int = 5) -> None:
        super().__init__()
        for name, k in (("k_vehicle", k_vehicle), ("k_pedestrian", k_pedestrian)):
            if k < 1:
                raise ValueError(f"ConstantVelocity: {name}={k}; expected at least 1 velocity to average")
        self.k_vehicle, self.k_pedestrian = int(k_vehicle), int(k_pedestrian)

    def velocity(self, batch: SceneBatch) -> Tensor:
        """[A, 2] metres per second: mean of each agent's last k defined backward differences."""
        defined = batch.obs_valid.clone()
        defined[:, 1:] &= batch.obs_valid[:, :-1]
        defined[:, 0] = False
        k = torch.where(batch.agent_type == schema.VEHICLE, self.k_vehicle, self.k_pedestrian)
        age = torch.arange(batch.t_obs - 1, -1, -1, device=k.device)  # 0 at the last observed frame
        use = (defined & (age[None] < k[:, None])).to(batch.obs_vel.dtype)
        return (batch.obs_vel * use[..., None]).sum(1) / use.sum(1, keepdim=True).clamp(min=1.0)

    def displacement(self, batch: SceneBatch) -> Tensor:
        """[A, 2] metres per frame: :meth:`velocity` times the frame interval, the step that the
        baselines' constant-velocity bases (``cv_base``) start from."""
        return self.velocity(batch) * batch.dt

    @staticmethod
    def persisted_action(actions: Tensor, none_class: int) -> Tensor:
        """[A] the last observed action that is not ``None``; ``Moving`` (0) where there is none."""
        known = actions != none_class
        t = torch.arange(actions.shape[1], device=actions.device)
        last = torch.where(known, t, -1).amax(1)
        chosen = actions.gather(1, last.clamp(min=0)[:, None]).squeeze(1)
        return torch.where(last >= 0, chosen, torch.zeros_like(chosen))

    def loss(self, batch: SceneBatch) -> dict[str, Tensor]:
        """Nothing to learn: a zero loss, so validation logs the same loss keys as other models."""
        return {"total": batch.obs_pos.new_zeros(())}

    @torch.no_grad()
    def predict(self, batch: SceneBatch, num_samples: int) -> Forecast:
        steps = torch.arange(1, batch.t_fut + 1, dtype=batch.obs_pos.dtype, device=batch.obs_pos.device)
        traj = batch.last_obs_pos[:, None] + self.velocity(batch)[:, None] * (steps[None, :, None] * batch.dt)
        logits = []
        for actions, num, none in (
            (batch.obs_vehicle_action, schema.NUM_VEHICLE_INTENTS, schema.VEHICLE_NONE),
            (batch.obs_pedestrian_action, schema.NUM_PEDESTRIAN_INTENTS, schema.PEDESTRIAN_NONE),
        ):
            one_hot = F.one_hot(self.persisted_action(actions, none), num).to(traj.dtype) * PERSISTED_LOGIT
            logits.append(one_hot[None, :, None].expand(num_samples, -1, batch.t_fut, -1))
        return Forecast(
            traj=traj[None].expand(num_samples, -1, -1, -1),
            vehicle_intent_logits=logits[0],
            pedestrian_intent_logits=logits[1],
        )
