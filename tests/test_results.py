"""Results tables and figures from hand-written metrics.json files with known means and stds."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pandas as pd
import pytest

from loki_exp.data import schema
from loki_exp.results import tables
from loki_exp.results.__main__ import main, make_all
from loki_exp.results.collect import RunFileError, load_runs
from loki_exp.sweep import JobRecord, write_status
from results_fixture import write_run


@pytest.fixture()
def runs_dir(tmp_path: Path) -> Path:
    root = tmp_path / "runs"
    write_run(root, "ours_s1", "ours", 1, **{"test__N1__ADE__pedestrian": 0.5, "test__N20__minADE__turn": 1.0})
    write_run(root, "ours_s2", "ours", 2, **{"test__N1__ADE__pedestrian": 0.7, "test__N20__minADE__turn": 2.0})
    write_run(root, "pecnet_s1", "pecnet", 1, protocol="endpoint",
              **{"test__N20__minADE__vehicle": 0.9, "test__N20__minADE_per_agent__vehicle": 0.8})
    write_run(root, "oracle_5", "ours_ic_oracle_5.0hz", 1, oracle_hz=5.0, **{"test__N1__ADE__vehicle": 2.0})
    write_run(root, "oracle_2.5", "ours_ic_oracle_2.5hz", 1, oracle_hz=2.5, **{"test__N1__ADE__vehicle": 2.4})
    write_run(root, "sgan_eth", "sgan_ethucy", 1, protocol="joint", data="ethucy", split="eth",
              **{"test__N20__minADE__all": 0.75, "test__N20__minFDE__all": 1.45})
    write_run(root, "cv_eth", "cv_ethucy", 1, data="ethucy", split="eth",
              **{"test__N20__minADE__all": 0.96, "test__N20__minFDE__all": 2.14})
    return root


def test_table2_mean_and_std_over_seeds(runs_dir: Path) -> None:
    runs = load_runs([runs_dir])
    long = tables.trajectory_table(runs, 1)
    ped = long[(long.experiment == "ours") & (long.category == "pedestrian") & (long.metric == "ADE")].iloc[0]
    assert ped["mean"] == pytest.approx(0.6) and ped["std"] == pytest.approx(math.sqrt(0.02))
    assert ped["n"] == ped["runs"] == 2 and ped["expected"] == 2
    assert set(long.experiment) == {"ours", "pecnet"}  # no oracle and no ETH/UCY runs in Tables 2 and 3
    wide = tables.trajectory_wide(long, " ± ")
    assert wide.loc["Pedestrians", ("Ours", "ADE")] == "0.60 ± 0.14"
    assert wide.loc["Pedestrians", ("PECNet", "ADE")] == "1.00 (n=1/2)"  # one seed of the table's two: said so
    assert wide.loc["seeds", ("PECNet", "ADE")] == "1/2" and wide.loc["seeds", ("Ours", "ADE")] == "2"
    assert list(wide.columns.get_level_values(0).unique()) == ["PECNet", "Ours"]  # the paper's column order


def test_table3_names_protocols_and_rescoring_uses_the_protocol_keys(runs_dir: Path) -> None:
    runs = load_runs([runs_dir])
    wide = tables.trajectory_wide(tables.trajectory_table(runs, 20), " ± ")
    assert wide.loc["Vehicles", ("PECNet", "minADE")] == "0.90 (n=1/2)"
    assert wide.loc["protocol", ("PECNet", "minADE")] == "endpoint"
    assert wide.loc["Turn", ("Ours", "minADE")] == "1.50 ± 0.71"
    rescored = tables.trajectory_wide(tables.trajectory_table(runs, 20, protocol="per_agent"), " ± ")
    assert rescored.loc["Vehicles", ("PECNet", "minADE")] == "0.80 (n=1/2)"
    assert rescored.loc["Turn", ("Ours", "minADE")] == "1.50 ± 0.71"  # already per agent
    joint = tables.trajectory_wide(tables.trajectory_table(runs, 20, protocol="joint"), " ± ")
    assert joint.loc["Pedestrians", ("Ours", "minADE")] == "1.50 ± 0.00"  # base + 0.5 in both seeds


def test_cli_scores_table3_per_agent_for_every_method_and_keeps_each_own_protocol_apart(runs_dir: Path,
                                                                                        tmp_path: Path) -> None:
    """Table 3 is the LOKI paper's minADE-N for every method (PECNet's per-agent 0.8, not its endpoint
    protocol's 0.9), the own-protocol table the methods' own; ``--protocol own`` makes that Table 3."""
    out = tmp_path / "out"
    assert main([str(runs_dir), "--out", str(out)]) == 0
    table3 = pd.read_csv(out / "tables" / "table3_n20.csv")
    pecnet = table3[(table3.experiment == "pecnet") & (table3.category == "vehicle") & (table3.metric == "minADE")]
    assert pecnet["mean"].tolist() == [pytest.approx(0.8)] and pecnet["protocol"].tolist() == ["per_agent"]
    own = pd.read_csv(out / "tables" / "table3_n20_own_protocols.csv")
    pecnet = own[(own.experiment == "pecnet") & (own.category == "vehicle") & (own.metric == "minADE")]
    assert pecnet["mean"].tolist() == [pytest.approx(0.9)] and pecnet["protocol"].tolist() == ["endpoint"]
    assert "best of N under the per_agent protocol" in (out / "tables" / "table3_n20.md").read_text()
    assert main([str(runs_dir), "--out", str(tmp_path / "own"), "--protocol", "own"]) == 0
    assert (tmp_path / "own" / "tables" / "table3_n20.csv").read_bytes() == \
        (out / "tables" / "table3_n20_own_protocols.csv").read_bytes()
    assert not (tmp_path / "own" / "tables" / "table3_n20_own_protocols.csv").exists()


def test_annotation_frequency_and_ethucy_tables(runs_dir: Path) -> None:
    runs = load_runs([runs_dir])
    freq = tables.annotation_frequency_table(runs)
    vehicle = freq[(freq.N == 1) & (freq.category == "vehicle")]
    assert vehicle["hz"].tolist() == [5.0, 2.5] and vehicle["mean"].tolist() == [2.0, 2.4]
    eth = tables.ethucy_table(runs)
    assert tables.annotation_frequency_wide(freq, " ± ").loc["ADE (N = 1): Vehicles", "5 Hz"] == "2.00"
    assert eth.loc["S-GAN", "eth"] == "0.75/1.45" and eth.loc["S-GAN", "hotel"] == "-"
    assert eth.loc["S-GAN", "AVG"] == "-"  # not all five splits
    assert eth.loc["Social-STGCNN (paper Tab. 1)", "AVG"] == "0.44/0.75"
    assert eth.loc["S-GAN 20V-20 (repo MODEL_ZOO)", "AVG"] == "0.48/0.96"  # (0.71+0.48+0.56+0.34+0.31)/5
    assert eth.loc["S-GAN", "protocol"] == "joint"
    # the reference first, named as one; one forecast, so no best-of-N protocol applies to it
    assert list(eth.index[:2]) == ["Constant velocity (reference)", "S-GAN"]
    assert eth.loc["Constant velocity (reference)", "eth"] == "0.96/2.14"
    assert eth.loc["Constant velocity (reference)", "protocol"] == "single forecast"


def test_cli_writes_markdown_latex_csv_and_figures(runs_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    assert main([str(runs_dir), "--out", str(out)]) == 0
    for name in ("table2_n1", "table3_n20", "annotation_frequency", "ethucy"):
        for ext in ("md", "tex", "csv"):
            assert (out / "tables" / f"{name}.{ext}").stat().st_size > 0, (name, ext)
    assert "0.60 ± 0.14" in (out / "tables" / "table2_n1.md").read_text()
    assert r"0.60 $\pm$ 0.14" in (out / "tables" / "table2_n1.tex").read_text()
    assert (out / "figures" / "annotation_frequency.png").stat().st_size > 1000
    assert len(pd.read_csv(out / "runs.csv")) == 7
    assert not (out / "tables" / "intention.md").exists()  # no method predicts intentions
    assert not (out / "tables" / "extra_metrics.md").exists()  # runs older than those metrics


def test_intention_figures_need_intention_keys(runs_dir: Path, tmp_path: Path) -> None:
    steps = {f"test__N{n}__intent_acc_step__{t}__{k:02d}": 0.9 - 0.01 * k
             for n in (1, 20) for t in ("vehicle", "pedestrian") for k in range(1, 26)}
    accs = {f"test__N{n}__intent_acc__{t}": 0.8 for n in (1, 20) for t in ("vehicle", "pedestrian")}
    confusion = {f"test__N{n}__intent_confusion__vehicle": [[1] * 8] * 8 for n in (1, 20)}
    write_run(runs_dir, "full", "ours_ic_sg", 1, **steps, **accs, **confusion)
    written = make_all([runs_dir], tmp_path / "out")
    names = {p.name for p in written}
    assert {"intention_horizon.png", "confusion_ours_ic_sg.png"} <= names


def test_bad_metrics_file_names_the_file_and_line(tmp_path: Path) -> None:
    bad = tmp_path / "r" / "metrics.json"
    bad.parent.mkdir()
    bad.write_text('{"experiment": "ours",\n "seed": }')
    with pytest.raises(RunFileError, match=r"r/metrics.json: line 2: not valid JSON"):
        load_runs([tmp_path])
    bad.write_text('{"experiment": "ours"}')
    with pytest.raises(RunFileError, match=r"missing run identity keys \['model', 'data', 'seed', 'protocol'\]"):
        load_runs([tmp_path])
    assert main([str(tmp_path / "nothing"), "--out", str(tmp_path / "o")]) == 2


def test_runs_with_other_settings_are_not_averaged_as_seeds(tmp_path):
    from loki_exp.results.collect import load_runs

    def run(name: str, seed: int, extra: list[str]) -> None:
        folder = tmp_path / name
        (folder / ".hydra").mkdir(parents=True)
        (folder / "metrics.json").write_text(json.dumps(
            {"experiment": "ours", "model": "loki", "data": "synth", "seed": seed, "protocol": "per_agent",
             "overrides": [], "test/N1/ADE/all": float(seed)}))
        (folder / ".hydra" / "overrides.yaml").write_text(
            "\n".join(f"- {o}" for o in ["+experiment=ours", f"seed={seed}", *extra]) + "\n")

    run("a", 1, [])
    run("b", 2, ["logger=csv", "~callbacks.progress_bar", "hydra.run.dir=x"])  # logging only: same method
    run("c", 3, ["debug=smoke"])
    frame = load_runs([tmp_path]).set_index("seed")
    assert frame.loc[1, "experiment"] == frame.loc[2, "experiment"] == "ours"
    assert frame.loc[3, "experiment"] == "ours [debug=smoke]"


def test_the_default_setting_keeps_the_plain_name_even_when_outnumbered(tmp_path):
    from loki_exp.results.collect import separate_settings

    frame = pd.DataFrame({"experiment": ["ours"] * 3, "settings": ["debug=smoke", "debug=smoke", ""]})
    assert list(separate_settings(frame)["experiment"]) == ["ours [debug=smoke]"] * 2 + ["ours"]


def test_runs_that_trained_on_an_older_default_split_are_not_averaged_with_the_new(tmp_path: Path) -> None:
    """A sweep before the default training split changed (no override tells it) next to a rerun after
    it, whose seed 2 is still pending: the rerun keeps the plain name with 1 of 2 seeds, the old runs
    become their own method, and no seed of one is averaged with (or dropped for) the other's."""

    def trained(path: Path, traffic: list[int]) -> None:
        payload = json.loads(path.read_text())
        payload["config"]["data"]["source"] = {"_target_": "loki_exp.data.sumo.source.SynthSource", "preset": "small",
                                               "seed": 0, "extra_train_seeds": [], "extra_train_traffic_seeds": traffic}
        path.write_text(json.dumps(payload))

    root = tmp_path / "runs"
    for seed, value in ((1, 1.0), (2, 2.0)):
        trained(write_run(root / "cpu-2026-12-23", f"ours_s{seed}", "ours", seed, base=value), [])
    trained(write_run(root / "cpu-2026-12-24", "ours_s1", "ours", 1, base=5.0), [2, 3])
    write_status(root / "cpu-2026-12-24", [sweep_job("ours", 2, status="pending", error=None)])
    runs = load_runs([root])
    by_method = runs.groupby("experiment")["trained_on"].agg(lambda s: sorted(set(s.dropna())))
    assert by_method.to_dict() == {"ours": ["small seed 0 + traffic 2,3"],
                                   "ours [trained on small seed 0]": ["small seed 0"]}
    long = tables.trajectory_table(runs, 1)
    vehicle = long[(long.category == "vehicle") & (long.metric == "ADE")].set_index("experiment")
    assert (vehicle.loc["ours", "mean"], vehicle.loc["ours", "n"], vehicle.loc["ours", "expected"]) == (5.0, 1, 2)
    assert (vehicle.loc["ours [trained on small seed 0]", "mean"], vehicle.loc["ours [trained on small seed 0]", "n"]) == (1.5, 2)


def sweep_job(experiment: str, seed: int, status: str = "failed", error: str | None = "ValueError: boom") -> JobRecord:
    return JobRecord(index=seed, dir=f"{experiment}_s{seed}", overrides=[f"+experiment={experiment}", f"seed={seed}"],
                     status=status, error=error,
                     identity={"experiment": experiment, "model": "m", "data": "synth", "seed": seed,
                               "protocol": "per_agent", "split": None, "oracle_intention_hz": None})


def test_failed_and_unfinished_runs_are_marked_missing_never_averaged_away(tmp_path: Path) -> None:
    root = tmp_path / "sweep"
    for seed, value in ((1, 1.0), (2, 2.0)):
        write_run(root, f"ours_s{seed}", "ours", seed, base=value)
        write_run(root, f"cv_s{seed}", "cv", seed, base=3.0)
    unfinished = write_run(root, "cv_s3", "cv", 3, base=100.0)  # fit ended, test never ran
    payload = json.loads(unfinished.read_text())
    unfinished.write_text(json.dumps({k: v for k, v in payload.items() if not k.startswith("test/")}))
    write_status(root, [sweep_job("ours", 3), sweep_job("cv", 3, status="pending", error=None),
                        sweep_job("sgan", 1), sweep_job("sgan", 2), sweep_job("sgan", 3, status="pending", error=None)])
    runs = load_runs([root])
    assert dict(runs.groupby("status").size()) == {"complete": 4, "failed": 3, "incomplete": 1, "pending": 1}
    long = tables.trajectory_table(runs, 1)
    ours = long[(long.experiment == "ours") & (long.category == "vehicle") & (long.metric == "ADE")].iloc[0]
    assert (ours["mean"], ours["n"], ours["runs"], ours["expected"]) == (1.5, 2, 2, 3)
    wide = tables.trajectory_wide(long, " ± ")
    assert wide.loc["Vehicles", ("Ours", "ADE")] == "1.50 ± 0.71 (n=2/3)"
    assert wide.loc["Vehicles", ("Constant velocity (reference)", "ADE")] == "3.00 ± 0.00 (n=2/3)"  # not 100
    assert wide.loc["Vehicles", ("S-GAN", "ADE")] == "missing" and wide.loc["seeds", ("S-GAN", "ADE")] == "0/3"
    assert list(wide.columns.get_level_values(0).unique()) == ["Constant velocity (reference)", "S-GAN", "Ours"]
    notes = tables.missing_notes(tables.table_runs(runs))
    assert "missing: Ours, seed 3 (failed: ValueError: boom)" in notes
    assert any(n.startswith("missing: Constant velocity (reference), seed 3 (incomplete: no test results") for n in notes)
    assert sum(n.startswith("missing: S-GAN") for n in notes) == 3
    out = tmp_path / "out"
    assert main([str(root), "--out", str(out)]) == 0
    markdown = (out / "tables" / "table2_n1.md").read_text()
    assert "- missing: Ours, seed 3 (failed: ValueError: boom)" in markdown
    assert "% missing: Ours, seed 3" in (out / "tables" / "table2_n1.tex").read_text()
    assert set(pd.read_csv(out / "runs.csv")["status"]) == {"complete", "failed", "incomplete", "pending"}


def intention_metrics(level: float) -> dict:
    keys = {f"test__N{n}__intent_acc_step__{t}__{k:02d}": level - 0.01 * k
            for n in (1, 20) for t in ("vehicle", "pedestrian") for k in range(1, 26)}
    for n in (1, 20):
        for t in ("vehicle", "pedestrian"):
            keys[f"test__N{n}__intent_acc__{t}"] = level + (0.1 if n > 1 else 0)
            keys[f"test__N{n}__intent_bacc__{t}"] = level / 2
    keys.update({f"test__N{n}__intent_confusion__vehicle": [[1] * 8] * 8 for n in (1, 20)})
    return keys


def test_intention_table_labels_both_settings_and_skips_methods_without_heads(tmp_path: Path) -> None:
    root = tmp_path / "runs"
    write_run(root, "cv", "cv", 1, **intention_metrics(0.5))
    write_run(root, "full1", "ours_ic_sg", 1, **intention_metrics(0.8))
    write_run(root, "full2", "ours_ic_sg", 2, **intention_metrics(0.6))
    write_run(root, "ours", "ours", 1, **{f"test__N{n}__intent_acc__{t}": None for n in (1, 20)
                                          for t in ("vehicle", "pedestrian")})
    runs = load_runs([root])
    wide = tables.intention_wide(tables.intention_table(runs), " ± ")
    assert list(dict.fromkeys(wide.index)) == ["Constant velocity (reference)", "Ours + IC + SG"]  # no "Ours"
    full = wide.loc["Ours + IC + SG"].set_index("samples")
    assert full.loc["N = 1: most likely sample (z = 0)", "Vehicles accuracy"] == "70.0 ± 14.1"
    assert full.loc["N = 20: sample selected by the ground truth", "Pedestrians accuracy"] == "80.0 ± 14.1"
    assert full.loc["N = 1: most likely sample (z = 0)", "Vehicles balanced accuracy"] == "35.0 ± 7.1"
    cv = wide.loc["Constant velocity (reference)"].set_index("samples")
    assert cv.loc["N = 1: most likely sample (z = 0)", "seeds"] == "1/2"
    assert cv.loc["N = 1: most likely sample (z = 0)", "Vehicles accuracy"] == "50.0 (n=1/2)"
    written = {p.name for p in make_all([root], tmp_path / "out")}
    assert {"intention.md", "intention.tex", "intention.csv", "intention_horizon.png", "confusion_cv.png",
            "confusion_ours_ic_sg.png"} <= written


def test_intention_table_tolerates_runs_without_balanced_accuracy(tmp_path: Path) -> None:
    root = tmp_path / "runs"
    old = {k: v for k, v in intention_metrics(0.8).items() if "intent_bacc" not in k}
    write_run(root, "full1", "ours_ic_sg", 1, **old)
    wide = tables.intention_wide(tables.intention_table(load_runs([root])), " ± ")
    assert wide.iloc[0]["Vehicles accuracy"] == "80.0" and wide.iloc[0]["Vehicles balanced accuracy"] == "-"


def test_extra_metrics_table_only_where_the_keys_exist(tmp_path: Path) -> None:
    root = tmp_path / "runs"
    extra = {f"test__N20__{m}__{g}": v for m, v in (("miss_rate", 0.25), ("brier_minFDE", 2.0), ("kde_nll", 5.0))
             for g in ("pedestrian", "vehicle", "lane_change", "turn", "all")}
    write_run(root, "new1", "ours", 1, **extra)
    write_run(root, "new2", "ours", 2, **{**extra, "test__N20__miss_rate__turn": 0.75})
    write_run(root, "old3", "ours", 3)  # older than the extra metrics
    runs = load_runs([root])
    wide = tables.extra_wide(tables.extra_metrics_table(runs), " ± ")
    assert wide.loc["Turn", ("Ours", "miss rate @2 m (%)")] == "50.0 ± 35.4 (n=2/3)"
    assert wide.loc["All", ("Ours", "Brier-minFDE (m)")] == "2.00 ± 0.00 (n=2/3)"
    assert wide.loc["seeds", ("Ours", "miss rate @2 m (%)")] == "3"
    out = tmp_path / "out"
    make_all([root], out)
    assert "no extra metrics in Ours, seed 3 (an older run)" in (out / "tables" / "extra_metrics.md").read_text()
    assert r"miss rate @2 m (\%)" in (out / "tables" / "extra_metrics.tex").read_text()


def test_a_seed_run_twice_counts_once_and_the_finished_run_wins(tmp_path: Path) -> None:
    write_run(tmp_path / "a", "ours_s1", "ours", 1, base=1.0)
    write_run(tmp_path / "b", "ours_s1", "ours", 1, base=3.0)  # the same seed again, in a later sweep folder
    (tmp_path / "c").mkdir()
    write_status(tmp_path / "c", [sweep_job("ours", 1)])  # and a failed retry
    runs = load_runs([tmp_path])
    assert len(runs) == 1 and runs.iloc[0]["run"] == "b/ours_s1"
    assert tables.trajectory_table(runs, 1)["mean"].iloc[0] == 3.0


def test_a_resumed_run_has_the_settings_of_an_uninterrupted_one():
    from loki_exp.results.collect import run_settings

    plain = run_settings(["+experiment=ours_ic_oracle", "model.cv_k_pedestrian=8", "seed=1"])
    assert plain == "model.cv_k_pedestrian=8"
    assert run_settings(["+experiment=ours_ic_oracle", "model.cv_k_pedestrian=8", "seed=1", "ckpt_path=last"]) == plain
    assert run_settings(["ckpt_path=/elsewhere/best.ckpt"]) == "ckpt_path=/elsewhere/best.ckpt"  # another model's weights


def test_a_job_run_through_a_launcher_has_the_settings_of_a_sequential_one():
    from loki_exp.results.collect import run_settings

    plain = run_settings(["+experiment=ours_ic_sg", "seed=2"])
    assert run_settings(["+experiment=ours_ic_sg", "launcher=joblib", "seed=2"]) == plain == ""
    assert run_settings(["+experiment=ours_ic_sg", "launcher=joblib", "threads=2"]) == "threads=2"  # that one counts
