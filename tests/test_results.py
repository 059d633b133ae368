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

GROUPS = schema.CATEGORIES + ("all",)


def write_run(root: Path, name: str, experiment: str, seed: int, protocol: str = "per_agent",
              base: float = 1.0, data: str = "synth", split: str | None = None, oracle_hz: float | None = None,
              **metrics: float) -> Path:
    """A metrics.json as MetricsJsonWriter writes it; every category's keys get ``base`` unless given."""
    payload: dict = {"experiment": experiment, "model": "loki", "data": data, "seed": seed, "protocol": protocol,
                     "overrides": [f"+experiment={experiment}", f"seed={seed}"],
                     "config": {"data": {"split": split}, "model": {"oracle_intention_hz": oracle_hz}}}
    for group in GROUPS:
        for n, names in ((1, ("ADE", "FDE")), (20, ("minADE", "minFDE"))):
            for metric in names:
                payload[f"test/N{n}/{metric}/{group}"] = base
                if n == 20:
                    for other in ("per_agent", "joint", "endpoint"):
                        if other != protocol:
                            payload[f"test/N20/{metric}_{other}/{group}"] = base + 0.5
            payload[f"test/N{n}/count/{group}"] = 10
    payload.update({key.replace("__", "/"): value for key, value in metrics.items()})
    path = root / name / "metrics.json"
    path.parent.mkdir(parents=True)
    path.write_text(json.dumps(payload))
    return path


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
    return root


def test_table2_mean_and_std_over_seeds(runs_dir: Path) -> None:
    runs = load_runs([runs_dir])
    long = tables.trajectory_table(runs, 1)
    ped = long[(long.experiment == "ours") & (long.category == "pedestrian") & (long.metric == "ADE")].iloc[0]
    assert ped["mean"] == pytest.approx(0.6) and ped["std"] == pytest.approx(math.sqrt(0.02)) and ped["seeds"] == 2
    assert set(long.experiment) == {"ours", "pecnet"}  # no oracle and no ETH/UCY runs in Tables 2 and 3
    wide = tables.trajectory_wide(long, " ± ")
    assert wide.loc["Pedestrians", ("Ours", "ADE")] == "0.60 ± 0.14"
    assert wide.loc["Pedestrians", ("PECNet", "ADE")] == "1.00"  # one seed: no std
    assert list(wide.columns.get_level_values(0).unique()) == ["PECNet", "Ours"]  # the paper's column order


def test_table3_names_protocols_and_rescoring_uses_the_protocol_keys(runs_dir: Path) -> None:
    runs = load_runs([runs_dir])
    wide = tables.trajectory_wide(tables.trajectory_table(runs, 20), " ± ")
    assert wide.loc["Vehicles", ("PECNet", "minADE")] == "0.90"
    assert wide.loc["protocol", ("PECNet", "minADE")] == "endpoint"
    assert wide.loc["Turn", ("Ours", "minADE")] == "1.50 ± 0.71"
    rescored = tables.trajectory_wide(tables.trajectory_table(runs, 20, protocol="per_agent"), " ± ")
    assert rescored.loc["Vehicles", ("PECNet", "minADE")] == "0.80"
    assert rescored.loc["Turn", ("Ours", "minADE")] == "1.50 ± 0.71"  # already per agent
    joint = tables.trajectory_wide(tables.trajectory_table(runs, 20, protocol="joint"), " ± ")
    assert joint.loc["Pedestrians", ("Ours", "minADE")] == "1.50 ± 0.00"  # base + 0.5 in both seeds


def test_annotation_frequency_and_ethucy_tables(runs_dir: Path) -> None:
    runs = load_runs([runs_dir])
    freq = tables.annotation_frequency_table(runs)
    vehicle = freq[(freq.N == 1) & (freq.category == "vehicle")]
    assert vehicle["hz"].tolist() == [5.0, 2.5] and vehicle["mean"].tolist() == [2.0, 2.4]
    eth = tables.ethucy_table(runs)
    assert eth.loc["sgan_ethucy", "eth"] == "0.75/1.45" and eth.loc["sgan_ethucy", "hotel"] == "-"
    assert eth.loc["sgan_ethucy", "AVG"] == "-"  # not all five splits
    assert eth.loc["Social-STGCNN (paper Tab. 1)", "AVG"] == "0.44/0.75"
    assert eth.loc["S-GAN 20V-20 (repo MODEL_ZOO)", "AVG"] == "0.48/0.96"  # (0.71+0.48+0.56+0.34+0.31)/5
    assert eth.loc["sgan_ethucy", "protocol"] == "joint"


def test_cli_writes_markdown_latex_csv_and_figures(runs_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    assert main([str(runs_dir), "--out", str(out)]) == 0
    for name in ("table2_n1", "table3_n20", "annotation_frequency", "ethucy"):
        for ext in ("md", "tex", "csv"):
            assert (out / f"{name}.{ext}").stat().st_size > 0, (name, ext)
    assert "0.60 ± 0.14" in (out / "table2_n1.md").read_text()
    assert r"0.60 $\pm$ 0.14" in (out / "table2_n1.tex").read_text()
    assert (out / "annotation_frequency.png").stat().st_size > 1000
    assert len(pd.read_csv(out / "runs.csv")) == 6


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
