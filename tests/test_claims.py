"""The paper's claims table on hand-written runs with known per-seed statistics."""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd
import pytest

from loki_exp.results import claims
from loki_exp.results.__main__ import main
from loki_exp.results.collect import load_runs
from results_fixture import GROUPS, write_run


def row(table: pd.DataFrame, text: str) -> pd.Series:
    matches = table[table["claim"].str.contains(text, regex=False)]
    assert len(matches) == 1, f"{text!r} matches {len(matches)} claims"
    return matches.iloc[0]


@pytest.mark.parametrize("mean,std,n,direction,expected", [
    (5.0, 1.0, 3, 1.0, claims.YES),
    (-5.0, 1.0, 3, 1.0, claims.NO),
    (-5.0, 1.0, 3, -2.8, claims.YES),  # the paper's gain is negative: a loss agrees with it
    (0.5, 1.0, 3, 1.0, claims.NOISE),
    (0.0, 0.0, 3, 1.0, claims.NOISE),
    (2.0, float("nan"), 1, 1.0, "yes (1 seed)"),
    (float("nan"), float("nan"), 0, 1.0, claims.MISSING),
])
def test_verdict_needs_the_papers_sign_by_more_than_the_seed_std(mean, std, n, direction, expected) -> None:
    assert claims.verdict(mean, std, n, direction) == expected


def test_gains_are_paired_by_seed_and_count_the_seeds_they_have(tmp_path: Path) -> None:
    """Ours 2.0 / 2.4 m, Ours + IC 1.5 / 1.8 m on seeds 1 / 2 (a 25 % gain on both); Ours + IC has no
    seed 3, so Ours' seed 3 (any value) is left out and the cell says n=2/3."""
    root = tmp_path / "runs"
    for seed, before, after in ((1, 2.0, 1.5), (2, 2.4, 1.8)):
        write_run(root, f"ours_{seed}", "ours", seed, base=before)
        write_run(root, f"ours_ic_{seed}", "ours_ic", seed, base=after)
    write_run(root, "ours_3", "ours", 3, base=9.0)
    table = claims.claims_table(load_runs([root]))
    gain = row(table, "Intention conditioning improves ADE (N = 1): Vehicles")
    assert gain["mean"] == pytest.approx(25.0) and gain["std"] == pytest.approx(0.0)
    assert (gain["n"], gain["expected"]) == (2, 3)
    assert gain["paper"] == "+5.9 %"  # (2.37 - 2.23) / 2.37 from the paper's Table 2
    assert gain["ours"] == "+25.0 ± 0.0 % (n=2/3)" and gain["holds"] == claims.YES
    pedestrians = row(table, "Intention conditioning improves minADE (N = 20): Pedestrians")
    assert pedestrians["paper"] == "-2.8 %" and pedestrians["holds"] == claims.NO  # we gain, the paper loses
    assert row(table, "The scene graph improves minADE (N = 20): Turn")["holds"] == claims.MISSING


def test_largest_gain_names_the_category(tmp_path: Path) -> None:
    root = tmp_path / "runs"
    for seed in (1, 2):
        write_run(root, f"ours_{seed}", "ours", seed, base=2.0)
        write_run(root, f"ours_ic_{seed}", "ours_ic", seed, base=1.9, test__N1__ADE__turn=1.0)
    largest = row(claims.claims_table(load_runs([root])), "gains most on lane change or turn (N = 1)")
    assert largest["ours"] == "largest on Turn (+50.0 %)" and largest["holds"] == claims.YES
    assert largest["paper"] == "largest on Lane Change (+15.7 %)"


def test_ordering_counts_the_pairs_in_the_papers_order_and_places_the_reference(tmp_path: Path) -> None:
    """The paper's order except PECNet and EvolveGraph swapped: 20 of 21 pairs; cv falls in between."""
    root = tmp_path / "runs"
    minade = {"ours_ic_sg": 1.0, "ours_ic": 1.1, "ours": 1.2, "evolvegraph": 1.3, "pecnet": 1.4, "cv": 1.5,
              "stgcnn": 1.6, "sgan": 1.7}
    for method, value in minade.items():
        write_run(root, method, method, 1, test__N20__minADE__vehicle=value)
    ordering = row(claims.claims_table(load_runs([root])), "Vehicles, minADE (N = 20)")
    assert ordering["mean"] == pytest.approx(20 / 21) and ordering["holds"] == claims.NO
    assert ordering["ours"].startswith("Ours + IC + SG 1.00 < Ours + IC 1.10 < Ours 1.20 < EvolveGraph 1.30 < "
                                       "PECNet 1.40 < Constant velocity (reference) 1.50 < S-STGCNN 1.60")
    assert ordering["ours"].endswith("20/21 pairs in the paper's order")


def test_ordering_scores_every_method_per_agent_unless_told_each_own_protocol(tmp_path: Path) -> None:
    """S-GAN's joint protocol gives 1.70 m, its per-agent best of 20 1.25 m: per agent (the LOKI
    paper's minADE-N, the default) it passes EvolveGraph, PECNet and S-STGCNN, so 17 of 21 pairs."""
    root = tmp_path / "runs"
    minade = {"ours_ic_sg": 1.0, "ours_ic": 1.1, "ours": 1.2, "evolvegraph": 1.3, "pecnet": 1.4, "cv": 1.5,
              "stgcnn": 1.6}
    for method, value in minade.items():
        write_run(root, method, method, 1, test__N20__minADE__vehicle=value)
    write_run(root, "sgan", "sgan", 1, protocol="joint", test__N20__minADE__vehicle=1.7,
              test__N20__minADE_per_agent__vehicle=1.25)
    runs = load_runs([root])
    per_agent = row(claims.claims_table(runs), "Vehicles, minADE (N = 20)")
    assert per_agent["mean"] == pytest.approx(17 / 21)
    assert per_agent["ours"].startswith("Ours + IC + SG 1.00 < Ours + IC 1.10 < Ours 1.20 < S-GAN 1.25 < ")
    own = row(claims.claims_table(runs, protocol=None), "Vehicles, minADE (N = 20)")
    assert own["mean"] == pytest.approx(20 / 21) and own["ours"].split(";")[0].endswith("S-GAN 1.70")


def test_horizon_and_sampling_claims_read_the_full_models_step_accuracies(tmp_path: Path) -> None:
    root = tmp_path / "runs"
    for seed, drop in ((1, 0.2), (2, 0.4)):
        steps = {}
        for n, acc in ((1, {"vehicle": 0.7, "pedestrian": 0.9}), (20, {"vehicle": 0.8, "pedestrian": 0.92})):
            for agent, value in acc.items():
                steps[f"test__N{n}__intent_acc__{agent}"] = value
                steps[f"test__N{n}__intent_acc_step__{agent}__01"] = 0.9
                steps[f"test__N{n}__intent_acc_step__{agent}__25"] = 0.9 - drop
        write_run(root, f"full_{seed}", "ours_ic_sg", seed, **steps)
    table = claims.claims_table(load_runs([root]))
    falls = row(table, "falls with the horizon: Vehicles, N = 1 ")
    assert falls["mean"] == pytest.approx(30.0) and falls["std"] == pytest.approx(math.sqrt(200.0))
    assert falls["holds"] == claims.YES  # 30 points, std 14.1
    sampling = row(table, "Sampling")
    assert sampling["mean"] == pytest.approx(8.0)  # vehicles +10 points, pedestrians +2
    assert sampling["ours"].endswith("vehicle +10.0, pedestrian +2.0 points")


def test_frequency_claims_fit_a_line_through_the_mean_ade(tmp_path: Path) -> None:
    """ADE = 1 + 0.1 (5 - hz) m in every category: +40 % at 1 Hz, equal for pedestrians, R^2 = 1;
    minADE-20 = 0.5 + 0.02 (5 - hz) m: +16 % at 1 Hz, slope -20 mm per Hz (its own rows)."""
    root = tmp_path / "runs"
    for hz in (5.0, 2.5, 1.0):
        multi = 0.5 + 0.02 * (5 - hz)
        n20 = {f"test__N20__minADE{suffix}__{group}": multi for group in GROUPS for suffix in ("", "_per_agent")}
        for seed in (1, 2):
            write_run(root, f"oracle_{hz}_{seed}", "ours_ic_oracle", seed, oracle_hz=hz, base=1 + 0.1 * (5 - hz), **n20)
    write_run(root, "cv", "cv", 1)  # a finished Table 2 run, so the table is written
    table = claims.claims_table(load_runs([root]))
    lane = row(table, "worsen ADE (N = 1): Lane Change")
    assert lane["mean"] == pytest.approx(40.0) and lane["holds"] == claims.YES and lane["expected"] == 2
    assert row(table, "pedestrians less than vehicles, N = 1")["holds"] == claims.NOISE  # 0 points either way
    line = row(table, "ADE (N = 1) worsens roughly linearly")
    assert line["mean"] == pytest.approx(1.0) and line["holds"] == claims.YES
    assert line["ours"] == "R^2 1.00 over 3 frequencies, slope -100 mm per Hz"
    turn = row(table, "worsen minADE (N = 20): Turn")
    assert turn["mean"] == pytest.approx(16.0) and turn["holds"] == claims.YES
    assert row(table, "pedestrians less than vehicles, N = 20")["holds"] == claims.NOISE
    assert row(table, "minADE (N = 20) worsens roughly linearly")["ours"] == "R^2 1.00 over 3 frequencies, slope -20 mm per Hz"
    assert main([str(root), "--out", str(tmp_path / "out")]) == 0
    markdown = (tmp_path / "out" / "tables" / "claims.md").read_text()
    assert "| 1   | Vehicles, minADE (N = 20)" in markdown and "missing: Ours + IC + SG" in markdown
