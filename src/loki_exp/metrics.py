"""The paper's metrics, and a few beyond it, as torchmetrics ``Metric`` classes (sum states: DDP-exact).

Which agents are scored: ``batch.is_target & batch.has_loss``, i.e. agents with a complete 8 s track
that are not cut-in samples (supplement §B.1: "we do not compute a loss or predict on trajectories
that contain Cut in"). Context agents (not present for all 40 frames) are never scored.

Trajectory errors (paper eq. 5-6) are averaged per agent: ADE is the mean L2 error over the valid
future steps, FDE the error at the last valid step. With K > 1 samples three best-of-N protocols
are available (``reference/baselines.md`` §2); they differ a lot, so every table names its protocol:

* ``per_agent`` (Social-STGCNN, the paper's default): minADE and minFDE each minimised
  independently per agent over the K samples;
* ``joint`` (S-GAN): per scene, agent type and sample, sum the errors of the scene's scored agents
  of that type; every agent takes its group's sample with the smallest sum (ADE and FDE selected
  separately, as S-GAN). S-GAN defined it on pedestrian-only scenes; in a LOKI scene a sum over both
  types would let the vehicles' metre-sized errors choose the pedestrians' sample (the
  pedestrians' row of a table would then score the vehicles' choice), so each type of a scene is
  its own group, as if S-GAN's evaluation ran on the scene's pedestrians and on its vehicles
  (:func:`joint_groups`; on ETH/UCY, pedestrians only, the groups are the scenes);
* ``endpoint`` (PECNet): per agent the sample whose final point is closest to the ground truth;
  ADE is that sample's ADE (not the min ADE), FDE its endpoint error.

Intentions: frame-wise accuracy, balanced accuracy (mean per-class recall), confusion matrix and
accuracy per future step, per agent type, on the scored agents' frames whose ground-truth class is
one the paper scores (no ``None``, no ``Cut in``, no ignore label). The predicted class is the argmax
over those scored classes only: ``None`` and ``Cut in`` are never trained (weight 0 in the loss), so
their logits are arbitrary and would otherwise steal frames. Which sample's intentions are scored:

* N = 1: the model's one forecast, for the LOKI model its **most likely sample (z = 0)**;
* N > 1: the **sample selected by the ground truth**, i.e. the sample the trajectory protocol chose
  for that agent (``per_agent`` and ``joint``: the minADE sample; ``endpoint``: the min-FDE one),
  which is how the paper's N = 20 intention figures read (the goal sample that best explains the
  future). It uses the future, so it is an oracle-selected score, not a deployable one.

Beyond the paper (issue 12), per category like the others, from the K samples (:class:`SampleQuality`):

* ``miss_rate``: fraction of scored agents whose best-of-K FDE (per-agent min over the samples,
  whatever the primary protocol) exceeds :data:`MISS_THRESHOLD` = 2 m (Argoverse);
* ``brier_minFDE``: that min FDE + (1 - p)², p the probability of the min-FDE sample
  (``Forecast.sample_prob``; a model that gives none is taken as uniform, p = 1/K) (Argoverse 2);
* ``kde_nll``: Trajectron++'s KDE negative log-likelihood: per future step a Gaussian kernel density
  over the K sampled positions, bandwidth by Scott's rule (the samples' covariance times
  K^(-1/3), as ``scipy.stats.gaussian_kde``) plus a floor of :data:`KDE_BANDWIDTH_FLOOR` m in
  quadrature (K identical samples, e.g. a deterministic model, would otherwise give a singular
  kernel, where Trajectron++ returns NaN); the log-density of the ground truth is clamped below at
  :data:`KDE_LOG_PDF_LOWER_BOUND` = -20 as Trajectron++ does; averaged over the agent's valid
  steps, then over agents. NaN for N = 1 (no density from one sample).

Miss rate and Brier-minFDE are defined at N = 1 too (the single forecast's FDE; p = 1).
"""

from __future__ import annotations

import math
import warnings
from typing import Sequence

import torch
from torch import Tensor
from torchmetrics import Metric

from loki_exp.data import schema
from loki_exp.data.batch import Forecast, SceneBatch
from loki_exp.metric_keys import best_of_names, check_protocols, protocol_error, relative_key

#: Category names of the trajectory metrics: the paper's four plus every scored agent.
GROUPS: tuple[str, ...] = schema.CATEGORIES + ("all",)
#: Final-displacement error (m) above which a best-of-K forecast is a miss (Argoverse).
MISS_THRESHOLD: float = 2.0
#: Lower bound on a KDE log-density (Trajectron++'s): one far-off ground truth cannot dominate the mean.
KDE_LOG_PDF_LOWER_BOUND: float = -20.0
#: Standard deviation (m) added in quadrature to the Scott's-rule KDE bandwidth, so that identical
#: samples still give a proper density (about the position noise of the annotations).
KDE_BANDWIDTH_FLOOR: float = 0.1


def scored_agents(batch: SceneBatch) -> Tensor:
    """[A] bool: the agents every metric scores (complete targets that are not cut-in samples)."""
    return batch.is_target & batch.has_loss


def sample_errors(traj: Tensor, fut_pos: Tensor, fut_valid: Tensor) -> tuple[Tensor, Tensor]:
    """Per-sample ADE and FDE, both [K, A]; agents with no valid future step get 0.

    ``traj`` [K, A, T, 2], ``fut_pos`` [A, T, 2], ``fut_valid`` [A, T].
    """
    dist = torch.linalg.vector_norm(traj - fut_pos[None], dim=-1)  # [K, A, T]
    valid = fut_valid[None].to(dist.dtype)
    steps = valid.sum(-1).clamp(min=1.0)
    ade = (dist * valid).sum(-1) / steps
    steps_idx = torch.arange(fut_valid.shape[1], device=fut_valid.device)
    last = torch.where(fut_valid, steps_idx, -1).amax(-1).clamp(min=0)  # [A] last valid step
    fde = dist.gather(-1, last[None, :, None].expand(dist.shape[0], -1, 1)).squeeze(-1)
    fde = fde * fut_valid.any(-1)[None].to(dist.dtype)
    return ade, fde


def joint_groups(batch: SceneBatch) -> tuple[Tensor, int]:
    """The ``joint`` protocol's groups: (group index [A], number of groups), one per scene and agent
    type. S-GAN's variety loss groups the same way with ``variety_by_type`` (:class:`loki_exp.models.sgan.SocialGAN`)."""
    types = len(schema.AGENT_TYPES)
    return batch.scene * types + batch.agent_type, batch.num_scenes * types


def select_by_protocol(
    ade: Tensor, fde: Tensor, batch: SceneBatch, scored: Tensor, protocol: str
) -> tuple[Tensor, Tensor, Tensor]:
    """Best-of-K under ``protocol``: per-agent (ADE [A], FDE [A], sample index [A] for intentions)."""
    if protocol == "per_agent":
        best_ade, index = ade.min(0)
        return best_ade, fde.min(0).values, index
    if protocol == "endpoint":
        best_fde, index = fde.min(0)
        return ade.gather(0, index[None]).squeeze(0), best_fde, index
    if protocol == "joint":
        weight = scored.to(ade.dtype)[None]
        group, num_groups = joint_groups(batch)

        def per_group_choice(err: Tensor) -> Tensor:
            totals = torch.zeros(err.shape[0], num_groups, dtype=err.dtype, device=err.device)
            totals.index_add_(1, group, err * weight)
            return totals.argmin(0)[group]  # [A]: the chosen sample of each agent's group

        index = per_group_choice(ade)
        fde_index = per_group_choice(fde)
        return ade.gather(0, index[None]).squeeze(0), fde.gather(0, fde_index[None]).squeeze(0), index
    raise protocol_error(protocol)


def category_masks(batch: SceneBatch, scored: Tensor) -> Tensor:
    """[G, A] bool: scored agents in each of :data:`GROUPS` (the paper's categories, then all)."""
    per_category = batch.category.T & scored[None]
    return torch.cat([per_category, scored[None]], dim=0)


class TrajectoryErrors(Metric):
    """Mean (min)ADE and (min)FDE per category under one best-of-K protocol.

    ``compute`` returns ``{"ADE/<group>": ..., "FDE/<group>": ..., "count/<group>": ...}``; a group
    with no scored agent gives NaN (written as null in metrics.json, never silently 0).
    """

    full_state_update = False
    higher_is_better = False

    def __init__(self, protocol: str = "per_agent", **kwargs) -> None:
        super().__init__(**kwargs)
        check_protocols([protocol])
        self.protocol = protocol
        groups = len(GROUPS)
        self.add_state("ade_sum", torch.zeros(groups, dtype=torch.float64), dist_reduce_fx="sum")
        self.add_state("fde_sum", torch.zeros(groups, dtype=torch.float64), dist_reduce_fx="sum")
        self.add_state("count", torch.zeros(groups, dtype=torch.float64), dist_reduce_fx="sum")

    def update(self, traj: Tensor, batch: SceneBatch) -> None:
        scored = scored_agents(batch)
        ade, fde = sample_errors(traj, batch.fut_pos, batch.fut_valid)
        ade, fde, _ = select_by_protocol(ade, fde, batch, scored, self.protocol)
        masks = category_masks(batch, scored).to(torch.float64)
        self.ade_sum += masks @ ade.to(torch.float64)
        self.fde_sum += masks @ fde.to(torch.float64)
        self.count += masks.sum(1)

    def compute(self) -> dict[str, Tensor]:
        out: dict[str, Tensor] = {}
        denom = torch.where(self.count > 0, self.count, torch.full_like(self.count, float("nan")))
        for g, name in enumerate(GROUPS):
            out[relative_key("ADE", name)] = self.ade_sum[g] / denom[g]
            out[relative_key("FDE", name)] = self.fde_sum[g] / denom[g]
            out[relative_key("count", name)] = self.count[g]
        return out


def scored_class_mask(num_classes: int, scored: Sequence[int]) -> Tensor:
    """[C] bool: the classes a head's accuracy is scored on (the paper's confusion-matrix classes)."""
    mask = torch.zeros(num_classes, dtype=torch.bool)
    mask[list(scored)] = True
    return mask


def scored_intention_frames(logits: Tensor, batch: SceneBatch, type_code: int,
                            scored_class: Tensor) -> tuple[Tensor, Tensor]:
    """(prediction, frames) [A, T] each for one agent type and one sample's ``logits`` [A, T, C]:
    the predicted class among the scored ones (``scored_class`` [C] bool), and the frames intention
    accuracy counts (a scored ground-truth class, a valid future step, a scored agent of the type)."""
    c = logits.shape[-1]
    pred = logits.masked_fill(~scored_class, float("-inf")).argmax(-1)
    gt = batch.fut_intent
    gt_scored = (gt >= 0) & (gt < c) & scored_class[gt.clamp(0, c - 1)]
    frame = gt_scored & batch.fut_valid & (scored_agents(batch) & (batch.agent_type == type_code))[:, None]
    return pred, frame


class IntentionAccuracy(Metric):
    """Frame-wise intention accuracy, balanced accuracy, accuracy per step and confusion matrix of one type.

    Rows of the confusion matrix are ground truth, columns predictions, over the type's whole
    vocabulary (:data:`schema.VEHICLE_INTENTS` or :data:`schema.PEDESTRIAN_INTENTS`); only frames with
    a scored ground-truth class are counted and only scored classes are predicted, so the None and
    Cut-in rows and columns stay 0. Balanced accuracy is the mean recall over the scored classes
    present in the ground truth (a majority-class predictor scores 1 / #classes, not the class
    prior), computed from the summed confusion matrix, so it reduces exactly across processes.
    """

    full_state_update = False
    higher_is_better = True

    def __init__(self, agent_type: str, horizon: int, **kwargs) -> None:
        super().__init__(**kwargs)
        if agent_type == "vehicle":
            self.type_code, num_classes, scored_classes = (
                schema.VEHICLE, schema.NUM_VEHICLE_INTENTS, schema.VEHICLE_SCORED_INTENTS)
        elif agent_type == "pedestrian":
            self.type_code, num_classes, scored_classes = (
                schema.PEDESTRIAN, schema.NUM_PEDESTRIAN_INTENTS, schema.PEDESTRIAN_SCORED_INTENTS)
        else:
            raise ValueError(f"unknown agent type {agent_type!r}; expected one of {schema.AGENT_TYPES}")
        self.agent_type = agent_type
        self.num_classes = num_classes
        self.register_buffer("scored_class", scored_class_mask(num_classes, scored_classes), persistent=False)
        self.add_state("confusion", torch.zeros(num_classes, num_classes, dtype=torch.float64), dist_reduce_fx="sum")
        self.add_state("step_correct", torch.zeros(horizon, dtype=torch.float64), dist_reduce_fx="sum")
        self.add_state("step_count", torch.zeros(horizon, dtype=torch.float64), dist_reduce_fx="sum")

    def update(self, logits: Tensor, batch: SceneBatch, sample_index: Tensor) -> None:
        """``logits`` [K, A, T, C] of this agent type's head; ``sample_index`` [A] picks one sample."""
        k, a, t, c = logits.shape
        if c != self.num_classes:
            raise ValueError(f"{self.agent_type} intention logits have {c} classes, expected {self.num_classes}")
        chosen = logits.gather(0, sample_index[None, :, None, None].expand(1, a, t, c)).squeeze(0)
        pred, frame = scored_intention_frames(chosen, batch, self.type_code, self.scored_class)
        gt = batch.fut_intent
        pairs = gt[frame] * c + pred[frame]
        self.confusion += torch.bincount(pairs, minlength=c * c).reshape(c, c).to(torch.float64)
        correct = (pred == gt) & frame
        self.step_correct += correct.sum(0).to(torch.float64)
        self.step_count += frame.sum(0).to(torch.float64)

    def compute(self) -> dict[str, Tensor]:
        total = self.step_count.sum()
        nan = torch.tensor(float("nan"), dtype=torch.float64, device=total.device)
        acc = torch.where(total > 0, self.step_correct.sum() / total.clamp(min=1), nan)
        step_acc = torch.where(self.step_count > 0, self.step_correct / self.step_count.clamp(min=1), nan)
        out: dict[str, Tensor] = {
            relative_key("intent_acc", self.agent_type): acc,
            relative_key("intent_bacc", self.agent_type): self.balanced_accuracy(),
            relative_key("intent_count", self.agent_type): total,
            relative_key("intent_confusion", self.agent_type): self.confusion.clone(),
        }
        for step in range(step_acc.shape[0]):
            out[relative_key("intent_acc_step", self.agent_type, step=step + 1)] = step_acc[step]
        return out

    def balanced_accuracy(self) -> Tensor:
        """Mean recall over the scored classes with ground-truth frames; NaN when there are none."""
        support = self.confusion.sum(1)
        present = self.scored_class & (support > 0)
        if not present.any():
            return torch.tensor(float("nan"), dtype=torch.float64, device=support.device)
        return (self.confusion.diagonal()[present] / support[present]).mean()


def kde_log_density(traj: Tensor, fut_pos: Tensor, floor: float = KDE_BANDWIDTH_FLOOR) -> Tensor:
    """[A, T] log-density of the ground truth under a per-step Gaussian KDE of the K samples (K ≥ 2).

    Kernel covariance: the samples' unbiased covariance times Scott's factor squared, K^(-2/(d+4))
    = K^(-1/3) for d = 2, plus ``floor``² I. Not clamped (see :class:`SampleQuality`). float64.
    """
    k = traj.shape[0]
    if k < 2:
        raise ValueError(f"a kernel density needs at least 2 samples, got {k}")
    samples = traj.to(torch.float64)
    centred = samples - samples.mean(0, keepdim=True)
    cov = torch.einsum("katd,kate->atde", centred, centred) / (k - 1)  # [A, T, 2, 2]
    eye = torch.eye(2, dtype=torch.float64, device=traj.device)
    bandwidth = cov * k ** (-1.0 / 3.0) + floor**2 * eye
    kernels = torch.distributions.MultivariateNormal(
        samples, covariance_matrix=bandwidth, validate_args=False)  # one kernel shape per (agent, step)
    log_kernel = kernels.log_prob(fut_pos.to(torch.float64)[None])  # [K, A, T]
    return torch.logsumexp(log_kernel, 0) - math.log(k)


class SampleQuality(Metric):
    """Miss rate, Brier-minFDE and KDE NLL per category (metrics beyond the paper; module docstring).

    Independent of the best-of-N protocol: the chosen sample is each agent's min-FDE one.
    ``compute`` returns ``{"miss_rate/<group>", "brier_minFDE/<group>", "kde_nll/<group>"}``, NaN for
    an empty group and ``kde_nll`` NaN when every update had a single sample.
    """

    full_state_update = False
    higher_is_better = False

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        groups = len(GROUPS)
        for name in ("miss_sum", "brier_sum", "count", "nll_sum", "nll_count"):
            self.add_state(name, torch.zeros(groups, dtype=torch.float64), dist_reduce_fx="sum")

    def update(self, traj: Tensor, batch: SceneBatch, sample_prob: Tensor | None = None) -> None:
        """``traj`` [K, A, T, 2]; ``sample_prob`` [K, A] (sums to 1 over K) or None for uniform."""
        k = traj.shape[0]
        masks = category_masks(batch, scored_agents(batch)).to(torch.float64)
        _, fde = sample_errors(traj, batch.fut_pos, batch.fut_valid)
        min_fde, chosen = fde.to(torch.float64).min(0)
        if sample_prob is None:
            prob = torch.full_like(min_fde, 1.0 / k)
        else:
            if tuple(sample_prob.shape) != tuple(fde.shape):
                raise ValueError(f"sample_prob has shape {tuple(sample_prob.shape)}, expected {tuple(fde.shape)}")
            prob = sample_prob.to(torch.float64).gather(0, chosen[None]).squeeze(0)
        self.miss_sum += masks @ (min_fde > MISS_THRESHOLD).to(torch.float64)
        self.brier_sum += masks @ (min_fde + (1.0 - prob) ** 2)
        self.count += masks.sum(1)
        if k < 2:
            return
        log_density = kde_log_density(traj, batch.fut_pos).clamp(min=KDE_LOG_PDF_LOWER_BOUND)
        valid = batch.fut_valid.to(torch.float64)
        nll = -(log_density * valid).sum(1) / valid.sum(1).clamp(min=1.0)  # [A] mean over valid steps
        has_future = masks * batch.fut_valid.any(1).to(torch.float64)[None]
        self.nll_sum += has_future @ nll
        self.nll_count += has_future.sum(1)

    def compute(self) -> dict[str, Tensor]:
        nan = torch.full_like(self.count, float("nan"))
        count = torch.where(self.count > 0, self.count, nan)
        nll_count = torch.where(self.nll_count > 0, self.nll_count, nan)
        out: dict[str, Tensor] = {}
        for g, name in enumerate(GROUPS):
            out[relative_key("miss_rate", name)] = self.miss_sum[g] / count[g]
            out[relative_key("brier_minFDE", name)] = self.brier_sum[g] / count[g]
            out[relative_key("kde_nll", name)] = self.nll_sum[g] / nll_count[g]
        return out


class ForecastMetrics(torch.nn.Module):
    """Every metric of one evaluation setting (one N): trajectories under each protocol, intentions.

    ``results()`` gives flat keys relative to ``<stage>/N<k>/`` (:func:`loki_exp.metric_keys.relative_key`;
    the grammar is :mod:`loki_exp.metric_keys`'s): ``minADE/vehicle`` for the primary
    protocol and, for K > 1, ``minADE_<protocol>/vehicle`` for the primary and every extra one,
    ``intent_acc/vehicle``, ``intent_bacc/vehicle``, ``intent_acc_step/vehicle/07``,
    ``intent_confusion/vehicle`` (a matrix), ``miss_rate/all``, ``brier_minFDE/all``,
    ``kde_nll/all``, ``count/all``. Every key is there whatever the model predicts (intention
    metrics NaN for a model without intention heads, ``kde_nll`` NaN for N = 1), so every method's
    metrics.json has the same keys and any table can name a protocol without knowing each run's
    primary one. Intentions at N = 1 are the most likely sample's (z = 0 for the LOKI model), at
    N > 1 those of the sample selected by the ground truth under the primary protocol.
    """

    def __init__(self, num_samples: int, horizon: int, protocol: str, extra_protocols: Sequence[str] = ()) -> None:
        super().__init__()
        self.num_samples = num_samples
        self.protocol = protocol
        protocols = [protocol] + [p for p in extra_protocols if p != protocol] if num_samples > 1 else [protocol]
        self.trajectory = torch.nn.ModuleDict({p: TrajectoryErrors(p) for p in protocols})
        self.intention = torch.nn.ModuleDict({t: IntentionAccuracy(t, horizon) for t in schema.AGENT_TYPES})
        self.samples = SampleQuality()

    def update(self, forecast: Forecast, batch: SceneBatch) -> None:
        if forecast.num_samples != self.num_samples:
            raise ValueError(f"forecast has {forecast.num_samples} samples, metrics expect {self.num_samples}")
        for metric in self.trajectory.values():
            metric.update(forecast.traj, batch)
        self.samples.update(forecast.traj, batch, forecast.sample_prob)
        heads = {"vehicle": forecast.vehicle_intent_logits, "pedestrian": forecast.pedestrian_intent_logits}
        if all(h is None for h in heads.values()):
            return
        ade, fde = sample_errors(forecast.traj, batch.fut_pos, batch.fut_valid)
        _, _, index = select_by_protocol(ade, fde, batch, scored_agents(batch), self.protocol)
        for agent_type, logits in heads.items():
            if logits is not None:
                self.intention[agent_type].update(logits, batch, index)

    def results(self) -> dict[str, Tensor]:
        ade_name, fde_name = best_of_names(self.num_samples)
        out: dict[str, Tensor] = {}
        for protocol, metric in self.trajectory.items():
            computed = metric.compute()  # ADE, FDE and count per group (TrajectoryErrors.compute)
            for group in GROUPS:
                for kind, name in (("ADE", ade_name), ("FDE", fde_name)):
                    value = computed[relative_key(kind, group)]
                    if protocol == self.protocol:
                        out[relative_key(name, group)] = value
                    if self.num_samples > 1:
                        out[relative_key(name, group, protocol)] = value
                if protocol == self.protocol:
                    out[relative_key("count", group)] = computed[relative_key("count", group)]
        out.update(self.samples.compute())
        for metric in self.intention.values():
            with warnings.catch_warnings():  # never updated for a model without intention heads: NaN, count 0
                warnings.filterwarnings("ignore", message="The ``compute`` method of metric", category=UserWarning)
                out.update(metric.compute())
        return out

    def reset(self) -> None:
        for metric in list(self.trajectory.values()) + list(self.intention.values()) + [self.samples]:
            metric.reset()
