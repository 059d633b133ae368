"""The paper's claims checked on our runs: one row per claim with the paper's figure, ours, and whether it holds.

The claims are those of the paper's Sections 5.2-5.4 (ordering of the methods, the gains of intention
conditioning (IC) and of the scene graph (SG), intention accuracy over the horizon and with
sampling, the effect of the annotation frequency). Each is a statistic computed **per seed**, pairing
the runs of the methods it compares by seed, and reported as mean ± std over the seeds that have
every run it needs; the paper's side is computed the same way from its Tables 2 and 3
(:data:`~loki_exp.results.published.PUBLISHED_LOKI`) or quoted from its text where it gives only a
figure. The verdict (:func:`verdict`) is one of

* ``yes`` / ``no``: our mean points the paper's way / the other way, by more than the std over seeds;
* ``within seed noise``: the mean is no larger than the std over seeds, so the seeds do not decide;
* ``missing``: a run the claim needs has not finished (the notes under the table say which).

With one seed there is no std: the verdict is the sign alone and says ``(1 seed)``. Nothing here is
tuned: the statistics are fixed in advance and read the test split only (``stage=`` to read another).
One addition came after a reading: the annotation-frequency claim's N = 20 rows, written on
2026-12-24 once its N = 1 rows had been read on that day's sweep (the paper's figure says "ADE"
without an N; README, claim 5').
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Callable

import numpy as np
import pandas as pd

from loki_exp.data import schema
from loki_exp.metric_keys import metric_key, parse, step_prefix
from loki_exp.results.collect import complete
from loki_exp.results.published import PUBLISHED_LOKI
from loki_exp.results.tables import CATEGORY_LABELS, AGENT_LABELS, LOKI_PROTOCOL, REFERENCE_METHOD, \
    expected_seeds, method_label, protocol_key, run_value, table_runs

#: The paper's ordering of Table 3's vehicle minADE, best first.
PAPER_ORDER: tuple[str, ...] = ("ours_ic_sg", "ours_ic", "ours", "pecnet", "evolvegraph", "stgcnn", "sgan")
ORACLE = "ours_ic_oracle"
#: Annotation frequencies of the paper's figure compared by the claims, highest and lowest.
FULL_HZ, LOWEST_HZ = 5.0, 1.0
#: R^2 of a straight line through the mean ADE against the frequency above which "roughly linear" holds.
LINEAR_R2 = 0.8
NONLINEAR = ("lane_change", "turn")

YES, NO, NOISE, MISSING = "yes", "no", "within seed noise", "missing"


@dataclass(frozen=True)
class Claim:
    """One row: what is claimed, the paper's figure, our statistic over seeds and the verdict."""

    claim: str
    paper: str
    ours: str
    holds: str
    mean: float = float("nan")
    std: float = float("nan")
    n: int = 0
    expected: int = 0


def verdict(mean: float, std: float, n: int, direction: float) -> str:
    """``yes``/``no`` when ``mean`` has/lacks the sign of ``direction`` by more than ``std``; see the module docstring."""
    if n == 0 or math.isnan(mean):
        return MISSING
    agrees = YES if mean * direction > 0 else NO
    if n == 1:
        return f"{agrees} (1 seed)"
    return NOISE if abs(mean) <= std else agrees


def seed_values(runs: pd.DataFrame, experiment: str, key: Callable[[pd.Series], str] | str,
                hz: float | None = None) -> pd.Series:
    """seed -> the metric of each finished run of ``experiment`` (at oracle frequency ``hz``)."""
    key_of = key if callable(key) else (lambda run: key)
    members = complete(runs[runs["experiment"] == experiment])
    if hz is not None:
        members = members[np.isclose(members["oracle_intention_hz"].astype(float), hz)]
    values = {run["seed"]: run_value(run, key_of(run)) for _, run in members.iterrows()}
    return pd.Series(values, dtype=float).dropna()


def paired(statistic: Callable[..., pd.Series], *series: pd.Series) -> pd.Series:
    """``statistic`` of the series on the seeds all of them have."""
    common = sorted(set.intersection(*(set(s.index) for s in series))) if series else []
    return statistic(*(s.loc[common] for s in series))


def summary_claim(claim: str, paper: str, values: pd.Series, direction: float, expected: int,
                  unit: str = " %", digits: int = 1) -> Claim:
    """A claim whose statistic is ``values`` (one per seed), read against the sign of ``direction``."""
    n = len(values)
    mean = float(values.mean()) if n else float("nan")
    std = float(values.std()) if n > 1 else float("nan")
    if n == 0:
        ours = MISSING
    else:
        ours = f"{mean:+.{digits}f}" + (f" ± {std:.{digits}f}" if n > 1 else "") + unit
        ours += f" (n={n}/{expected})" if n < expected else ""
    return Claim(claim, paper, ours, verdict(mean, std, n, direction), mean, std, n, expected)


def relative_gain(before: pd.Series, after: pd.Series) -> pd.Series:
    """How much lower ``after`` is than ``before``, in % of ``before`` (positive = better)."""
    return 100.0 * (before - after) / before


def paper_gain(n: int, before: str, after: str, category: str) -> float:
    """:func:`relative_gain` of the paper's Table 2 (``n`` = 1) or 3 (``n`` = 20) ADE."""
    table = PUBLISHED_LOKI[n]
    return 100.0 * (table[before][category][0] - table[after][category][0]) / table[before][category][0]


def ade_key(stage: str, n: int, category: str, protocol: str | None = None) -> Callable[[pd.Series], str]:
    """Per run, ADE for one sample, minADE for several under ``protocol`` (None: the run's own)."""
    return protocol_key(stage, n, "ADE" if n == 1 else "minADE", category, protocol)


def ordering_claim(runs: pd.DataFrame, stage: str, n_multi: int, expected: int, protocol: str | None) -> Claim:
    """Claim 1: Table 3's ordering of the methods on vehicles (N = 20), and where the reference falls."""
    key = ade_key(stage, n_multi, "vehicle", protocol)
    means = {m: seed_values(runs, m, key) for m in PAPER_ORDER + (REFERENCE_METHOD,)}  # the reference placed in our ordering
    paper = " < ".join(f"{method_label(m)} {PUBLISHED_LOKI[20][m]['vehicle'][0]:.2f}" for m in PAPER_ORDER)
    claim = f"Vehicles, minADE (N = {n_multi}): {' < '.join(method_label(m) for m in PAPER_ORDER)}"
    absent = [m for m in PAPER_ORDER if means[m].empty]
    if absent:
        return Claim(claim, paper, MISSING + ": " + ", ".join(method_label(m) for m in absent), MISSING,
                     expected=expected)
    present = {m: float(v.mean()) for m, v in means.items() if not v.empty}
    ranked = sorted(present, key=present.get)
    ours = " < ".join(f"{method_label(m)} {present[m]:.2f}" for m in ranked)
    ours_order = [m for m in ranked if m in PAPER_ORDER]
    pairs = [(a, b) for i, a in enumerate(PAPER_ORDER) for b in PAPER_ORDER[i + 1:]]
    concordant = sum(ours_order.index(a) < ours_order.index(b) for a, b in pairs)
    fewest = min(len(means[m]) for m in PAPER_ORDER)
    ours += f"; {concordant}/{len(pairs)} pairs in the paper's order" + (
        f" (some methods n={fewest}/{expected})" if fewest < expected else "")
    return Claim(claim, paper, ours, YES if concordant == len(pairs) else NO, concordant / len(pairs),
                 n=fewest, expected=expected)


def gain_claims(runs: pd.DataFrame, stage: str, n: int, before: str, after: str, what: str,
                expected: int, protocol: str | None) -> list[Claim]:
    """Per category, how much ``after`` improves on ``before`` ((min)ADE, %), against the paper's gain."""
    claims = []
    for category in schema.CATEGORIES:
        key = ade_key(stage, n, category, protocol)
        values = paired(relative_gain, seed_values(runs, before, key), seed_values(runs, after, key))
        paper = paper_gain(20 if n > 1 else 1, before, after, category)
        text = f"{what} improves {'ADE' if n == 1 else 'minADE'} (N = {n}): {CATEGORY_LABELS[category]}"
        claims.append(summary_claim(text, f"{paper:+.1f} %", values, paper, expected))
    return claims


def largest_gain_claim(gains: list[Claim], n: int, expected: int) -> Claim:
    """Intention conditioning's gain (``gains``, per category) is largest on lane change or turn (the
    paper: 'especially nonlinear trajectories')."""
    paper_table = 20 if n > 1 else 1
    paper = {c: paper_gain(paper_table, "ours", "ours_ic", c) for c in schema.CATEGORIES}
    paper_best = max(paper, key=paper.get)
    claim = f"Intention conditioning gains most on lane change or turn (N = {n})"
    paper_text = f"largest on {CATEGORY_LABELS[paper_best]} ({paper[paper_best]:+.1f} %)"
    ours = {c: g.mean for c, g in zip(schema.CATEGORIES, gains) if not math.isnan(g.mean)}
    if len(ours) < len(schema.CATEGORIES):
        return Claim(claim, paper_text, MISSING, MISSING, expected=expected)
    best = max(ours, key=ours.get)
    fewest = min(g.n for g in gains)
    return Claim(claim, paper_text, f"largest on {CATEGORY_LABELS[best]} ({ours[best]:+.1f} %)",
                 YES if best in NONLINEAR else NO, n=fewest, expected=expected)


def horizon_claims(runs: pd.DataFrame, stage: str, n_multi: int, expected: int) -> list[Claim]:
    """Intention accuracy of the full model falls from the first to the last future frame (the paper's horizon figure)."""
    claims = []
    for agent in schema.AGENT_TYPES:
        for n in (1, n_multi):
            prefix = step_prefix(stage, n, "intent_acc_step", agent)
            steps = sorted((parse(c).step, c) for c in runs.columns if isinstance(c, str) and c.startswith(prefix))
            text = f"Intention accuracy falls with the horizon: {AGENT_LABELS[agent]}, N = {n}"
            if not steps:
                claims.append(Claim(text, "falls monotonically (horizon figure)", MISSING, MISSING, expected=expected))
                continue
            first = seed_values(runs, "ours_ic_sg", steps[0][1])
            last = seed_values(runs, "ours_ic_sg", steps[-1][1])
            drop = paired(lambda a, b: 100.0 * (a - b), first, last)
            claims.append(summary_claim(text + f" (frame {steps[0][0]} minus frame {steps[-1][0]})",
                                        "falls monotonically (horizon figure)", drop, 1.0, expected, unit=" points"))
    return claims


def sampling_claim(runs: pd.DataFrame, stage: str, n_multi: int, expected: int) -> Claim:
    """N = 20 sampling improves vehicle intention accuracy more than pedestrian (full model)."""
    def gain(agent: str) -> pd.Series:
        return paired(lambda a, b: 100.0 * (b - a), seed_values(runs, "ours_ic_sg", metric_key(stage, 1, "intent_acc", agent)),
                      seed_values(runs, "ours_ic_sg", metric_key(stage, n_multi, "intent_acc", agent)))
    vehicle, pedestrian = gain("vehicle"), gain("pedestrian")
    claim = summary_claim(f"Sampling (N = {n_multi} vs 1) raises vehicle intention accuracy more than pedestrian "
                          "(vehicle gain minus pedestrian gain)", "vehicles much more, pedestrians slightly (horizon figure)",
                          paired(lambda v, p: v - p, vehicle, pedestrian), 1.0, expected, unit=" points")
    if claim.n:
        claim = Claim(**{**asdict(claim), "ours": claim.ours + f"; vehicle {vehicle.mean():+.1f}, "
                                                              f"pedestrian {pedestrian.mean():+.1f} points"})
    return claim


def frequency_claims(runs: pd.DataFrame, stage: str, n: int, expected: int, protocol: str | None) -> list[Claim]:
    """Oracle intentions at 1 Hz instead of 5 Hz: worse (min)ADE at N = ``n`` for vehicles, lane change
    and turn, less so for pedestrians; roughly linear in the frequency (the paper's annotation-frequency
    figure, whose "ADE" names no N: rows for N = 1 and N = 20, as Tables 2 and 3)."""
    metric = "ADE" if n == 1 else "minADE"
    key = {c: ade_key(stage, n, c, protocol) for c in schema.CATEGORIES}
    increase = {c: paired(lambda full, low: 100.0 * (low - full) / full, seed_values(runs, ORACLE, key[c], FULL_HZ),
                          seed_values(runs, ORACLE, key[c], LOWEST_HZ)) for c in schema.CATEGORIES}
    claims = [summary_claim(f"Oracle intentions at {LOWEST_HZ:g} Hz instead of {FULL_HZ:g} Hz worsen {metric} (N = {n}): "
                            f"{CATEGORY_LABELS[c]}", "worse, mostly lane change and turn (annotation-frequency figure)", increase[c], 1.0,
                            expected) for c in ("vehicle",) + NONLINEAR]
    claims.append(summary_claim(f"... and pedestrians less than vehicles, N = {n} (vehicle increase minus pedestrian increase)",
                                "pedestrians not affected much (annotation-frequency figure)",
                                paired(lambda v, p: v - p, increase["vehicle"], increase["pedestrian"]), 1.0, expected,
                                unit=" points"))
    claims.append(linearity_claim(runs, key["vehicle"], f"{metric} (N = {n})", expected))
    return claims


def linearity_claim(runs: pd.DataFrame, key: Callable[[pd.Series], str], metric: str, expected: int) -> Claim:
    """R^2 of a line through the vehicles' mean ``metric`` against the annotation frequency (every frequency run)."""
    oracle = complete(runs[runs["experiment"] == ORACLE])
    claim = f"{metric} worsens roughly linearly as the frequency drops: vehicles (R^2 of a line, >= {LINEAR_R2} holds)"
    hz = sorted(set(oracle["oracle_intention_hz"].dropna().astype(float)))
    means = [seed_values(runs, ORACLE, key, h).mean() for h in hz]
    if len(hz) < 3:
        return Claim(claim, "roughly linear (annotation-frequency figure)", MISSING, MISSING, expected=expected)
    slope, intercept = np.polyfit(hz, means, 1)
    residual = np.asarray(means) - (slope * np.asarray(hz) + intercept)
    r2 = 1.0 - float(np.sum(residual ** 2) / np.sum((np.asarray(means) - np.mean(means)) ** 2))
    fewest = min(len(seed_values(runs, ORACLE, key, h)) for h in hz)
    ours = f"R^2 {r2:.2f} over {len(hz)} frequencies, slope {1000 * slope:+.0f} mm per Hz"
    ours += f" (n={fewest}/{expected})" if fewest < expected else ""
    return Claim(claim, "roughly linear (annotation-frequency figure)", ours, YES if r2 >= LINEAR_R2 and slope < 0 else NO, r2,
                 n=fewest, expected=expected)


def claims_table(runs: pd.DataFrame, stage: str = "test", n_multi: int = 20,
                 protocol: str | None = LOKI_PROTOCOL) -> pd.DataFrame:
    """Every claim as a row (numbered from 1): the text columns and the numeric mean, std, n, expected;
    N > 1 figures under ``protocol`` for every method (None: each run's own), as Table 3."""
    trajectory = table_runs(runs)
    expected = expected_seeds(trajectory)
    rows: list[Claim] = [ordering_claim(trajectory, stage, n_multi, expected, protocol)]
    for n in (1, n_multi):
        gains = gain_claims(trajectory, stage, n, "ours", "ours_ic", "Intention conditioning", expected, protocol)
        rows += gains + [largest_gain_claim(gains, n, expected)]
    rows += gain_claims(trajectory, stage, n_multi, "ours_ic", "ours_ic_sg", "The scene graph", expected, protocol)
    rows += horizon_claims(trajectory, stage, n_multi, expected)
    rows.append(sampling_claim(trajectory, stage, n_multi, expected))
    oracle = runs[runs["experiment"] == ORACLE]
    for n in (1, n_multi):
        rows += frequency_claims(runs, stage, n, expected_seeds(oracle), protocol)
    table = pd.DataFrame([asdict(c) for c in rows])
    table.index = pd.RangeIndex(1, len(table) + 1, name="#")
    return table


def claims_wide(table: pd.DataFrame, pm: str) -> pd.DataFrame:
    """The text columns, the ± of the rendering (Markdown or LaTeX) in place of the plain one."""
    text = table[["claim", "paper", "ours", "holds"]].copy()
    text["ours"] = text["ours"].str.replace(" ± ", pm, regex=False)
    return text

