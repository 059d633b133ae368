"""The Lightning data module every dataset goes through.

A dataset is a :class:`SampleSource` (LOKI reader + windows, the SUMO benchmark, ETH/UCY) that turns
its files into :class:`~loki_exp.data.batch.SceneSample` lists per split; every data config builds
a :class:`SceneDataModule` given its source (``data.source``). The data module only batches them:
one scene graph per batch (:func:`~loki_exp.data.batch.collate_scenes`), and, for training, a
sampler that draws windows with rare manoeuvres more often (``oversample``). It is also the one
place models get data statistics from (:meth:`SceneDataModule.training_samples`).
"""

from __future__ import annotations

import logging
from functools import partial
from typing import Any, Protocol, Sequence

import lightning as L
import torch
from torch.utils.data import DataLoader, DistributedSampler, Sampler

from loki_exp.data.augment import mirror_sample
from loki_exp.data.batch import SceneSample, collate_scenes
from loki_exp.data.schema import SPLITS

log = logging.getLogger(__name__)



class SampleSource(Protocol):
    """Anything that yields the windows of one split of a dataset."""

    def load(self, split: str) -> list[SceneSample]:
        """Samples of ``split`` (one of train, val, test), built or read from the cache."""
        ...


class EpochSeededSampler(Sampler[int]):
    """Training order from a generator seeded by (seed, epoch) alone: uniform shuffling, or, with
    ``weights``, weighted draws with replacement (rare-manoeuvre oversampling). ``draws`` indices
    per epoch (default all ``num_samples``): with mirrored copies the epoch keeps its length.

    Lightning calls ``set_epoch`` before each epoch; because nothing else feeds the order (not the
    global RNG that validation sampling advances), a run resumed from a checkpoint replays the
    epochs an uninterrupted run would.
    """

    def __init__(self, num_samples: int, seed: int, weights: torch.Tensor | None = None,
                 draws: int | None = None) -> None:
        self.num_samples = num_samples
        self.draws = num_samples if draws is None else draws
        self.seed = seed
        self.weights = weights
        self.epoch = 0

    def set_epoch(self, epoch: int) -> None:
        self.epoch = epoch

    def __iter__(self):
        generator = torch.Generator().manual_seed(self.seed * 1_000_003 + self.epoch)
        if self.weights is None:
            order = torch.randperm(self.num_samples, generator=generator)[: self.draws]
        else:
            order = torch.multinomial(self.weights, self.draws, replacement=True, generator=generator)
        return iter(order.tolist())

    def __len__(self) -> int:
        return self.draws


class EvaluationShard(DistributedSampler):
    """One process's share of an evaluation split under data parallelism: every ``num_replicas``-th
    window from ``rank``, without the padding :class:`DistributedSampler` adds (it repeats windows
    so that every process gets as many, and a repeated window would be scored twice by the summed
    metric states). Being a ``DistributedSampler``, Lightning keeps it instead of wrapping its own."""

    def __init__(self, dataset: Sequence, num_replicas: int, rank: int) -> None:
        super().__init__(dataset, num_replicas=num_replicas, rank=rank, shuffle=False)

    def _indices(self) -> range:
        return range(self.rank, len(self.dataset), self.num_replicas)

    def __iter__(self):
        return iter(self._indices())

    def __len__(self) -> int:
        return len(self._indices())


class StepShard(DistributedSampler):
    """One process's share of every optimiser step under data parallelism: the epoch order of
    ``order`` (an :class:`EpochSeededSampler`) is cut into steps of ``batch_size`` draws, and each
    step's draws are dealt so that the W processes get equal counts and near-equal agents.

    Why not Lightning's wrapper: it shuffles the sampler's draws again before dealing every W-th, so
    a step's scenes were not the ones a single process batches, and a step waits for the process
    dealt more agents (a step's time grows with its agents; dealt at random, the larger half of a
    training step held 5 % more agents than the mean half, 10 % at the 90th percentile). Here, per
    step, the draws go largest first to the process with fewest agents so far that still has room
    (the greedy rule for two equal bins). A last step with fewer draws than processes is padded by
    repeating its draws, so every process makes as many steps (a DDP step waits for all of them).
    Being a ``DistributedSampler``, Lightning keeps it.
    """

    def __init__(self, order: EpochSeededSampler, sizes: Sequence[int], batch_size: int,
                 num_replicas: int, rank: int) -> None:
        super().__init__(range(len(sizes)), num_replicas=num_replicas, rank=rank, shuffle=False)
        self.order, self.sizes, self.batch_size = order, list(sizes), batch_size

    def set_epoch(self, epoch: int) -> None:
        super().set_epoch(epoch)
        self.order.set_epoch(epoch)

    def deal(self, step: Sequence[int]) -> list[list[int]]:
        """Each process's draws of one step, in the step's order."""
        step = list(step)
        while len(step) < self.num_replicas:
            step += step[: self.num_replicas - len(step)]
        room = [len(step) // self.num_replicas + (r < len(step) % self.num_replicas) for r in range(self.num_replicas)]
        load, dealt = [0] * self.num_replicas, [[] for _ in range(self.num_replicas)]
        for position in sorted(range(len(step)), key=lambda i: -self.sizes[step[i]]):
            target = min((r for r in range(self.num_replicas) if len(dealt[r]) < room[r]), key=lambda r: load[r])
            dealt[target].append(position)
            load[target] += self.sizes[step[position]]
        return [[step[i] for i in sorted(positions)] for positions in dealt]

    def __iter__(self):
        draws = list(self.order)
        for start in range(0, len(draws), self.batch_size):
            yield from self.deal(draws[start:start + self.batch_size])[self.rank]

    def __len__(self) -> int:
        full, rest = divmod(len(self.order), self.batch_size)
        last = max(rest, self.num_replicas) if rest else 0
        return full * (self.batch_size // self.num_replicas) + last // self.num_replicas + (self.rank < last % self.num_replicas)


class SceneDataModule(L.LightningDataModule):
    """Batches scenes of a :class:`SampleSource`; ``batch_size`` counts the scenes of one optimiser
    step (paper: 32), over all processes of a data-parallel run (``trainer=ddp``, ``ddp_cpu``): each
    of W processes batches ``batch_size / W`` of them, dealt from the scenes a single process would
    batch for that step, with near-equal agents (:class:`StepShard`). ``eval_batch_size`` is per
    process (it changes no number).

    ``mirror``: training draws from every window and its mirror image (:mod:`loki_exp.data.augment`),
    as many windows per epoch as without it.
    """

    def __init__(
        self,
        source: SampleSource,
        batch_size: int = 32,
        eval_batch_size: int | None = None,
        agent_radius: float = 20.0,
        road_radius: float = 35.0,
        oversample: bool = True,
        num_workers: int = 0,
        limit_samples: int | None = None,
        seed: int = 0,
        mirror: bool = False,
        **settings: Any,
    ) -> None:
        super().__init__()
        self.source = source
        self.batch_size = batch_size
        self.eval_batch_size = eval_batch_size or batch_size
        self.collate = partial(collate_scenes, agent_radius=agent_radius, road_radius=road_radius)
        self.oversample = oversample
        self.num_workers = num_workers
        self.limit_samples = limit_samples
        self.seed = seed
        self.mirror = mirror
        # ``settings``: the data config's own keys that its source interpolates (``data.windows``,
        # ``data.root``, ``data.split``), top-level so that overrides and model configs stay short
        # (``data.split=eth``, ``${data.windows.obs_len}``); the data module does not read them.
        self.samples: dict[str, list[SceneSample]] = {}

    def setup(self, stage: str | None = None) -> None:
        for split in SPLITS:
            if split in self.samples:
                continue
            samples = self.source.load(split)
            if self.limit_samples is not None:
                samples = samples[: self.limit_samples]
            if not samples:
                raise ValueError(
                    f"data split {split!r} of {type(self.source).__name__} has no samples; expected at least one "
                    "window: more scenarios (data.source.preset), shorter windows (data.windows.obs_len, "
                    "pred_len), larger split fractions (data.windows.val_fraction, test_fraction), or "
                    "data.limit_samples > 0")
            self.samples[split] = samples
            targets = sum(int(s.is_target.sum()) for s in samples)
            log.info("split %s: %d windows, %d target agents", split, len(samples), targets)

    # ------------------------------------------------------------- the data-statistics hook
    def training_samples(self) -> Sequence[SceneSample]:
        """The training windows, for :meth:`~loki_exp.models.base.ForecastModel.fit_data_statistics`
        (called by :meth:`~loki_exp.system.ForecastSystem.setup`): the one way a model sees data
        outside a batch. Needs :meth:`setup` first."""
        if not self.samples.get("train"):
            raise RuntimeError(f"{type(self).__name__} has no training samples; call setup() first")
        return self.samples["train"]

    def future_length(self) -> int:
        """Future frames per window (the metrics' horizon), from the first split set up."""
        split = next((s for s in SPLITS if self.samples.get(s)), None)
        if split is None:
            raise RuntimeError(f"{type(self).__name__} has no samples; call setup() first")
        return int(self.samples[split][0].fut_pos.shape[1])

    def _loader(self, split: str, shuffle: bool) -> DataLoader:
        samples: list[SceneSample] = list(self.samples[split])
        trainer = self.trainer
        processes = trainer.world_size if trainer is not None else 1
        if self.batch_size % processes:
            raise ValueError(f"data.batch_size={self.batch_size} scenes per step cannot be split over "
                             f"{processes} data-parallel processes; expected a multiple of {processes}")
        sampler = None
        if not shuffle and processes > 1:
            sampler = EvaluationShard(samples, processes, trainer.global_rank)
        if shuffle:
            draws = len(samples)
            if self.mirror:
                samples += [mirror_sample(s) for s in samples]
            weights = None
            if self.oversample:
                weights = torch.tensor([s.oversample_weight for s in samples], dtype=torch.double)
            sampler = EpochSeededSampler(len(samples), self.seed, weights, draws)
            if processes > 1:
                sampler = StepShard(sampler, [s.num_agents for s in samples], self.batch_size, processes,
                                    trainer.global_rank)
            sampler.set_epoch(trainer.current_epoch if trainer is not None else 0)  # a resumed run's epoch
        return DataLoader(
            samples,
            batch_size=self.batch_size // processes if split == "train" else self.eval_batch_size,
            sampler=sampler,
            collate_fn=self.collate,
            num_workers=self.num_workers,
            generator=torch.Generator().manual_seed(self.seed),  # worker seeds, not the global RNG
        )

    def train_dataloader(self) -> DataLoader:
        return self._loader("train", shuffle=True)

    def val_dataloader(self) -> DataLoader:
        return self._loader("val", shuffle=False)

    def test_dataloader(self) -> DataLoader:
        return self._loader("test", shuffle=False)
