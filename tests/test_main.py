"""The Hydra entry point: composition order, a real run's folder, failure exit codes, multirun, evaluate."""

from __future__ import annotations

import importlib.util
import json
import os
import resource
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from omegaconf import OmegaConf
from hydra import compose, initialize_config_dir

from loki_exp.__main__ import main as hydra_main
from loki_exp.evaluate import main as evaluate_main
from loki_exp.pipeline import check_schedule

ROOT = Path(__file__).resolve().parents[1]
CONF = ROOT / "conf"
TEST_CONF = Path(__file__).resolve().parent / "conf"
SEARCHPATH = f"hydra.searchpath=[file://{TEST_CONF}]"
EXPERIMENTS = sorted(p.stem for p in (CONF / "experiment").glob("*.yaml"))


def composed(*overrides: str):
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return compose("config", overrides=[SEARCHPATH, *overrides])


def run_cli(*args: str, module: str = "loki_exp", timeout: int = 240) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(TEST_CONF.parent), "OMP_NUM_THREADS": "1"}
    return subprocess.run([sys.executable, "-m", module, *args], cwd=ROOT, env=env, capture_output=True,
                          text=True, timeout=timeout)


def test_experiment_values_win_over_defaults_and_command_line_wins_over_experiment() -> None:
    default = composed("data=scenes", "model=tiny")
    assert default.system.lr == pytest.approx(1e-4) and default.seed == 42
    cfg = composed("+experiment=tiny_a")
    assert cfg.system.lr == pytest.approx(0.05) and cfg.seed == 3 and cfg.model.noise == 0.25
    assert cfg.system.optimizer.lr == pytest.approx(0.05)  # the optimiser follows system.lr
    assert list(cfg.system.num_samples) == [1, 4] and cfg.model._target_ == "tiny_model.TinyModel"
    cfg = composed("+experiment=tiny_b", "system.lr=0.2")
    assert cfg.system.lr == pytest.approx(0.2) and cfg.system.protocol == "joint" and cfg.seed == 3


@pytest.mark.parametrize("experiment", EXPERIMENTS)
def test_debug_smoke_limits_survive_every_experiment(experiment: str) -> None:
    """`+experiment=` is applied after debug: an experiment file must not undo the smoke limits."""
    cfg = composed(f"+experiment={experiment}", "debug=smoke")
    assert cfg.trainer.max_epochs == 1 and cfg.trainer.limit_train_batches == 3
    if cfg.data.source._target_ == "loki_exp.data.sumo.source.SynthSource":  # smoke's tiny data is synth's
        assert cfg.data.batch_size == 4 and cfg.data.limit_samples == 16
    assert composed(f"+experiment={experiment}", "epochs=7").trainer.max_epochs == 7


def run_in_process(*args: str) -> None:
    """``python -m loki_exp ARGS`` in this process (Hydra reads sys.argv; failures raise SystemExit)."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(sys, "argv", ["loki_exp", *args])
        hydra_main()


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    run_dir = tmp_path_factory.mktemp("run") / "r"
    run_in_process(SEARCHPATH, "+experiment=tiny_a", "trainer.max_epochs=2", f"hydra.run.dir={run_dir}")
    return run_dir


def test_run_folder_holds_config_checkpoints_and_metrics_json(finished_run: Path) -> None:
    for name in (".hydra/config.yaml", ".hydra/overrides.yaml", "config_tree.txt", "checkpoints/last.ckpt",
                 "csv/metrics.csv"):
        assert (finished_run / name).is_file(), name
    assert "lr: 0.05" in (finished_run / "config_tree.txt").read_text()
    metrics = json.loads((finished_run / "metrics.json").read_text())
    assert metrics["experiment"] == "tiny_a" and metrics["seed"] == 3 and metrics["model"] == "tiny"
    assert metrics["overrides"] == ["+experiment=tiny_a", "trainer.max_epochs=2"]
    assert metrics["test/N1/count/all"] == 24 and metrics["test/N1/count/pedestrian"] == 8
    assert metrics["test/N1/count/lane_change"] == 0 and metrics["test/N1/ADE/lane_change"] is None
    assert 0 < metrics["test/N4/minADE/all"] <= metrics["test/N1/ADE/all"]
    assert len(metrics["test/N1/intent_confusion/vehicle"]) == 8
    assert (finished_run / metrics["best_checkpoint"]).is_file()
    assert metrics["best/val/N4/minADE/all"] > 0  # the checkpoint monitor follows optimized_metric
    assert metrics["config"]["system"]["lr"] == 0.05
    assert metrics["cost/wall_s"] > 0 and metrics["cost/cpu_s"] > 0 and metrics["cost/peak_rss_mb"] > 100


def test_evaluate_reproduces_the_run_test_metrics(finished_run: Path, tmp_path: Path, capsys) -> None:
    written = json.loads((finished_run / "metrics.json").read_text())
    out = tmp_path / "again.json"
    assert evaluate_main([str(finished_run), "--out", str(out)]) == 0
    again = json.loads(out.read_text())
    test_keys = [k for k in written if k.startswith("test/")]
    assert len(test_keys) > 50
    for key in test_keys:
        if isinstance(written[key], list):  # confusion matrices: counts, exactly equal
            assert again[key] == written[key], key
        else:
            assert again[key] == pytest.approx(written[key], nan_ok=True), key
    assert again["evaluated_checkpoint"].endswith(written["best_checkpoint"])
    assert "category" in capsys.readouterr().out  # the summary table


def test_evaluate_on_validation_reproduces_the_run_last_validation(finished_run: Path, tmp_path: Path) -> None:
    """Validation reseeds itself (EpochSeed): the last checkpoint, saved after the run's last
    validation, scores the same N = 4 numbers (tiny_a samples with noise 0.25) when evaluated alone."""
    written = json.loads((finished_run / "metrics.json").read_text())
    out = tmp_path / "val.json"
    assert evaluate_main([str(finished_run), "--stage", "val", "--ckpt", "last", "--out", str(out)]) == 0
    again = json.loads(out.read_text())
    val_keys = [k for k in written if k.startswith("val/N4/") and isinstance(written[k], float)]
    assert len(val_keys) > 10 and written["val/N4/minADE/all"] < written["val/N1/ADE/all"]
    for key in val_keys:
        assert again[key] == pytest.approx(written[key], rel=1e-6, nan_ok=True), key


def test_evaluate_on_validation_with_a_changed_setting(finished_run: Path, capsys) -> None:
    """--stage val --set ...: validation scores of the same weights under a test-time setting, in
    evaluations/, and the run's own metrics.json untouched."""
    before = (finished_run / "metrics.json").read_text()
    assert evaluate_main([str(finished_run), "--stage", "val", "--set", "model.noise=0.0"]) == 0
    out = finished_run / "evaluations" / "val_model.noise=0.0.json"
    scored = json.loads(out.read_text())
    assert (finished_run / "metrics.json").read_text() == before
    assert scored["evaluated_stage"] == "val" and scored["evaluation_overrides"] == ["model.noise=0.0"]
    assert not any(k.startswith("test/") for k in scored)
    # without noise the 4 samples coincide with the mean: best of 4 = the single prediction
    assert scored["val/N4/minADE/all"] == pytest.approx(scored["val/N1/ADE/all"], rel=1e-6)
    assert evaluate_main([str(finished_run), "--stage", "val", "--out", str(out)]) == 0
    noisy = json.loads(out.read_text())
    assert noisy["val/N4/minADE/all"] < noisy["val/N1/ADE/all"]  # noise 0.25: best of 4 beats the mean
    assert noisy["val/N1/ADE/all"] == pytest.approx(scored["val/N1/ADE/all"], rel=1e-6)  # same weights
    assert "val metrics" in capsys.readouterr().out
    assert evaluate_main([str(finished_run), "--set", "model.nosie=0.0"]) == 2
    assert "the run's config has no key 'model.nosie'" in capsys.readouterr().err


def test_evaluate_overrides_change_keys_the_run_has_and_add_keys_it_predates() -> None:
    from loki_exp.evaluate import apply_overrides

    cfg = OmegaConf.create({"model": {"alpha": 1.0}})
    merged = apply_overrides(cfg, ["model.alpha=2.0", "+model.beta=[1]"])
    assert merged.model.alpha == 2.0 and list(merged.model.beta) == [1]
    with pytest.raises(ValueError, match=r"has no key 'model\.beta' \(\+model\.beta=\.\.\. adds it\)"):
        apply_overrides(cfg, ["model.beta=1"])
    with pytest.raises(ValueError, match="has 'model.alpha' already; drop the"):
        apply_overrides(cfg, ["+model.alpha=1"])


def test_evaluate_record_adopts_a_test_time_setting_for_the_run(finished_run: Path, tmp_path: Path) -> None:
    """--record rewrites a copy's metrics.json at the setting (both stages) and keeps the setting, so
    a later plain evaluate scores the same; recording again replaces the key, once."""
    run_dir = tmp_path / "copy"
    shutil.copytree(finished_run, run_dir)
    written = json.loads((run_dir / "metrics.json").read_text())
    assert evaluate_main([str(run_dir), "--record", "--set", "model.noise=0.0"]) == 0
    recorded = json.loads((run_dir / "metrics.json").read_text())
    assert recorded["recorded_test_time_overrides"] == ["model.noise=0.0"]
    assert recorded["config"]["model"]["noise"] == 0.0 and recorded["overrides"] == written["overrides"]
    for stage in ("val", "test"):  # without noise the best of 4 is the single prediction
        assert recorded[f"{stage}/N4/minADE/all"] == pytest.approx(recorded[f"{stage}/N1/ADE/all"], rel=1e-6)
        assert written[f"{stage}/N4/minADE/all"] < written[f"{stage}/N1/ADE/all"]
    assert recorded["test/N1/count/all"] == written["test/N1/count/all"]
    assert recorded["best_checkpoint"] == written["best_checkpoint"]
    again = tmp_path / "again.json"
    assert evaluate_main([str(run_dir), "--out", str(again)]) == 0  # the kept setting applies
    assert json.loads(again.read_text())["test/N4/minADE/all"] == pytest.approx(recorded["test/N4/minADE/all"])
    assert evaluate_main([str(run_dir), "--record", "--set", "+extra_setting=1"]) == 0  # a key it predates
    assert evaluate_main([str(run_dir), "--record", "--set", "+extra_setting=1"]) == 0  # the same again
    assert evaluate_main([str(run_dir), "--record", "--set", "model.noise=0.25"]) == 0
    assert OmegaConf.to_container(OmegaConf.load(run_dir / "test_time_overrides.yaml")) == [
        "model.noise=0.25", "+extra_setting=1"]
    restored = json.loads((run_dir / "metrics.json").read_text())
    assert restored["test/N4/minADE/all"] == pytest.approx(written["test/N4/minADE/all"], rel=1e-6)
    (run_dir / "metrics.json").write_text(json.dumps({**restored, "test/N4/minADE/all": 99.0}))
    assert evaluate_main([str(run_dir), "--record"]) == 0  # no setting: a re-score, settings kept
    rescored = json.loads((run_dir / "metrics.json").read_text())
    assert rescored["test/N4/minADE/all"] == pytest.approx(written["test/N4/minADE/all"], rel=1e-6)
    assert rescored["recorded_test_time_overrides"] == ["model.noise=0.25", "+extra_setting=1"]


def test_recorded_overrides_combine_one_entry_per_key_keeping_the_first_plus() -> None:
    from loki_exp.evaluate import combined_overrides

    assert combined_overrides(["+model.b=1", "model.a=2"], ["model.b=3", "+model.c=4"]) == [
        "+model.b=3", "model.a=2", "+model.c=4"]


def test_heldout_stage_scores_another_simulation_of_the_run_benchmark(finished_run: Path, capsys) -> None:
    from loki_exp.data.windows import WindowConfig, split_scenarios
    from loki_exp.evaluate import apply_overrides, heldout_overrides

    cfg = composed("+experiment=ours_ic_sg")  # data=synth, simulation seed 0
    overrides = heldout_overrides(cfg, 1)
    assert overrides == ["data.source.seed=1", "data.windows.test_fraction=0.9", "data.windows.val_fraction=0.05",
                         "data.source.extra_train_seeds=[]", "data.source.extra_train_traffic_seeds=[]"]
    windows = apply_overrides(cfg, overrides).data.windows
    assert OmegaConf.select(apply_overrides(cfg, overrides), "data.source.seed") == 1
    # the small preset's 64 scenarios: 58 scored, 3 + 3 left unused
    splits = split_scenarios([f"scenario_{i:03d}" for i in range(64)], WindowConfig.from_mapping(windows))
    assert [len(splits[s]) for s in ("train", "val", "test")] == [3, 3, 58]
    with pytest.raises(ValueError, match=r"trained on simulation seeds \[0, 2\]"):
        heldout_overrides(composed("+experiment=ours_ic_sg", "data.source.extra_train_seeds=[2]"), 2)
    # a run on another data source: a clear error before anything is built
    assert evaluate_main([str(finished_run), "--stage", "heldout"]) == 2
    assert "embedded benchmark (data=synth)" in capsys.readouterr().err


def test_heldout_traffic_stage_draws_new_traffic_on_the_run_networks(finished_run: Path, capsys) -> None:
    from loki_exp.evaluate import apply_overrides, heldout_overrides

    cfg = composed("+experiment=ours_ic_sg")  # data=synth, simulation seed 0, its own traffic and draws 2 and 3
    for trained in (2, 3):
        with pytest.raises(ValueError, match=r"trained on traffic draws \[2, 3\]"):
            heldout_overrides(cfg, trained, "heldout_traffic")
    overrides = heldout_overrides(cfg, 4, "heldout_traffic")
    assert overrides == ["data.source.traffic_seed=4", "data.windows.test_fraction=0.9",
                         "data.windows.val_fraction=0.05", "data.source.extra_train_seeds=[]",
                         "data.source.extra_train_traffic_seeds=[]"]
    source = apply_overrides(cfg, overrides).data.source
    assert (source.seed, source.traffic_seed) == (0, 4)  # the run's networks, traffic draw 4
    # a run made before the key existed gets it added; one trained on that very draw is refused
    older = OmegaConf.create(OmegaConf.to_container(cfg))
    del older.data.source["traffic_seed"]
    assert heldout_overrides(older, 4, "heldout_traffic")[0] == "+data.source.traffic_seed=4"
    with pytest.raises(ValueError, match=r"trained on traffic draws \[4, 2, 3\]"):
        heldout_overrides(composed("+experiment=ours_ic_sg", "data.source.traffic_seed=4"), 4, "heldout_traffic")
    with pytest.raises(ValueError, match=r"trained on traffic draws \[5\]"):
        heldout_overrides(composed("+experiment=ours_ic_sg", "data.source.extra_train_traffic_seeds=[5]"), 5,
                          "heldout_traffic")
    with pytest.raises(ValueError, match="stage 'train'"):
        heldout_overrides(cfg, 1, "train")
    assert evaluate_main([str(finished_run), "--stage", "heldout_traffic"]) == 2
    assert "--stage heldout_traffic scores another simulation of the embedded benchmark" in capsys.readouterr().err


def test_load_split_gives_the_diagnosis_tools_a_stage_s_windows(finished_run: Path) -> None:
    from loki_exp.evaluate import load_split
    from loki_exp.results.by_action import main as by_action_main

    run, samples = load_split(finished_run, "last", "test")
    assert not run.system.training
    assert len(samples) == len(run.datamodule.samples["test"]) > 0
    assert sum(int(s.is_target.sum()) for s in samples) == 24  # the run's own test/N1/count/all
    with pytest.raises(ValueError, match="stage 'dev'; expected one of"):
        load_split(finished_run, "last", "dev")
    with pytest.raises(ValueError, match=r"embedded benchmark \(data=synth\)"):
        load_split(finished_run, "last", "heldout")
    assert by_action_main([str(finished_run), "--stage", "heldout"]) == 2  # the tools' --stage heldout


def test_evaluate_of_a_folder_that_is_no_run_fails_clearly(tmp_path: Path, capsys) -> None:
    assert evaluate_main([str(tmp_path)]) == 2
    assert "is not the output folder of a loki_exp run" in capsys.readouterr().err


LOKI_FORMAT_METHODS = ("ours_ic_sg", "sgan", "stgcnn", "pecnet", "evolvegraph")


def test_a_model_with_nothing_to_fit_writes_its_validation_without_a_test(tmp_path: Path) -> None:
    """``+experiment=cv test=false`` validates only; its metrics.json must still hold that."""
    run_in_process(SEARCHPATH, "+experiment=cv", "data=scenes", "test=false", "logger=none", f"hydra.run.dir={tmp_path}")
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["experiment"] == "cv" and metrics["val/N1/ADE/all"] > 0
    assert not any(k.startswith("test/") for k in metrics)


def test_every_method_writes_the_same_metrics_json_keys(tmp_path: Path) -> None:
    """The LOKI model and the four baselines train and test on LOKI-format scenes (vehicles and
    pedestrians) and leave the same keys: every protocol, and intention keys (null for baselines)."""
    keys = {}
    for method in LOKI_FORMAT_METHODS:
        run_dir = tmp_path / method
        run_in_process(SEARCHPATH, f"+experiment={method}", "data=scenes", "trainer.max_epochs=1", "logger=none",
                       f"hydra.run.dir={run_dir}")
        metrics = json.loads((run_dir / "metrics.json").read_text())
        keys[method] = {k for k in metrics if k.startswith(("val/", "test/"))}
        assert metrics["test/N20/count/vehicle"] > 0 and metrics["test/N20/count/pedestrian"] > 0
        assert 0 < metrics["test/N20/minADE_per_agent/all"] <= metrics["test/N20/minADE_joint/all"]
        has_intentions = metrics["test/N1/intent_acc/vehicle"] is not None
        assert has_intentions == (method == "ours_ic_sg"), method
    assert len(keys["ours_ic_sg"]) > 300
    for method in LOKI_FORMAT_METHODS[1:]:
        assert keys[method] == keys["ours_ic_sg"], (method, sorted(keys[method] ^ keys["ours_ic_sg"])[:6])


def test_bad_config_exits_nonzero_with_the_reason(tmp_path: Path, capsys) -> None:
    with pytest.raises(SystemExit) as exit_info:
        run_in_process(SEARCHPATH, "+experiment=tiny_a", "system.protocol=best", f"hydra.run.dir={tmp_path}")
    assert exit_info.value.code != 0
    assert "system.protocol='best'; expected one of ('per_agent', 'joint', 'endpoint')" in capsys.readouterr().err


def test_two_job_multirun_leaves_two_metrics_files(tmp_path: Path) -> None:
    run_in_process("-m", SEARCHPATH, "+experiment=tiny_a,tiny_b", "trainer.max_epochs=1", "logger=none",
                   f"hydra.sweep.dir={tmp_path}")
    runs = sorted((json.loads(f.read_text()) for f in tmp_path.glob("*/metrics.json")), key=lambda m: m["experiment"])
    assert [(m["experiment"], m["protocol"]) for m in runs] == [("tiny_a", "per_agent"), ("tiny_b", "joint")]
    assert (tmp_path / "multirun.yaml").is_file()


@pytest.mark.slow
@pytest.mark.skipif(not {"ours", "ours_ic"} <= set(EXPERIMENTS), reason="needs the LOKI experiments")
@pytest.mark.skipif(importlib.util.find_spec("loki_exp.data.sumo.source") is None, reason="needs data=synth")
def test_paper_ablation_multirun_with_smoke_data(tmp_path: Path) -> None:
    proc = run_cli("-m", "+experiment=ours,ours_ic", "debug=smoke", f"hydra.sweep.dir={tmp_path}", timeout=1200)
    assert proc.returncode == 0, proc.stderr[-3000:]
    files = sorted(tmp_path.glob("*/metrics.json"))
    assert len(files) == 2
    for f in files:
        metrics = json.loads(f.read_text())
        assert metrics["test/N20/minADE/all"] is not None and metrics["test/N1/count/all"] > 0


SWEEPS = {"table2_3": "profile", "annotation_frequency": "profile", "ethucy": "profile_ethucy"}


@pytest.mark.parametrize("sweep", sorted(SWEEPS))
@pytest.mark.parametrize("profile", ["smoke", "cpu", "paper"])
def test_sweep_files_compose_and_name_existing_experiments(sweep: str, profile: str) -> None:
    with initialize_config_dir(config_dir=str(ROOT / "sweeps"), version_base="1.3"):
        cfg = compose(sweep, overrides=[f"hydra.searchpath=[file://{CONF}]", f"{SWEEPS[sweep]}={profile}"],
                      return_hydra_config=True)
    params = cfg.hydra.sweeper.params
    assert cfg.hydra.mode.name == "MULTIRUN" and cfg.hydra.sweep.dir.startswith(f"multirun/{sweep}/")
    assert set(params["+experiment"].split(",")) <= set(EXPERIMENTS)
    assert len(str(params.seed).split(",")) == {"smoke": 1, "cpu": 3 if sweep != "ethucy" else 1,
                                                "paper": 5 if sweep != "ethucy" else 3}[profile]
    if profile == "smoke":
        assert params.debug in ("smoke", "limit")
    if sweep == "ethucy" and profile == "cpu":
        assert params.schedule == "cpu"
    for experiment in params["+experiment"].split(","):  # each job's schedule= selects one of its own
        check_schedule(composed(f"+experiment={experiment}", f"schedule={params.get('schedule', 'paper')}"))


ETHUCY_SCHEDULES = {  # experiment: (paper epochs, cpu epochs)
    "sgan_ethucy": (300, 60), "stgcnn_ethucy": (250, 250), "pecnet_ethucy": (650, 100), "evolvegraph_ethucy": (120, 5),
    "cv_ethucy": (0, 0)}


@pytest.mark.parametrize("experiment", sorted(ETHUCY_SCHEDULES))
def test_ethucy_experiments_take_their_epochs_from_the_chosen_schedule(experiment: str) -> None:
    paper, cpu = ETHUCY_SCHEDULES[experiment]
    assert composed(f"+experiment={experiment}").trainer.max_epochs == paper
    cfg = composed(f"+experiment={experiment}", "schedule=cpu")
    assert cfg.trainer.max_epochs == cpu
    assert composed(f"+experiment={experiment}", "schedule=cpu", "epochs=3").trainer.max_epochs == 3
    if experiment == "pecnet_ethucy":
        assert cfg.system.optimizer.lr == pytest.approx(1e-3)
        assert composed(f"+experiment={experiment}").system.optimizer.lr == pytest.approx(3e-4)
    if experiment == "evolvegraph_ethucy":
        assert cfg.model.static_steps == 36


@pytest.mark.slow
def test_two_process_ddp_counts_every_target_once(tmp_path: Path) -> None:
    """DDP on two CPU processes (gloo, ``trainer=ddp_cpu``): the summed metric states count each
    validation and test target once, as one process does, on splits of odd size (5 and 3 windows),
    where a padding sampler would score a window twice."""
    counts = {}
    for name, trainer in (("one", ()), ("two", ("trainer=ddp_cpu",))):
        children = resource.getrusage(resource.RUSAGE_CHILDREN)
        run_in_process(SEARCHPATH, "+experiment=tiny_a", *trainer, "trainer.max_epochs=1", "data.source.num_val=5",
                       "data.source.num_test=3", f"hydra.run.dir={tmp_path / name}")
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        metrics = json.loads((tmp_path / name / "metrics.json").read_text())
        counts[name] = (metrics["val/N1/count/all"], metrics["test/N1/count/all"])
        # the run's CPU counts its spawned workers' (all of them started after the run's clock)
        workers_cpu = (after.ru_utime + after.ru_stime) - (children.ru_utime + children.ru_stime)
        assert metrics["cost/cpu_s"] >= workers_cpu - 0.1
        if trainer:
            assert workers_cpu > 1.0  # two fits' and two tests' processes ran
    assert counts["two"] == counts["one"] and counts["one"][0] > counts["one"][1] > 0


@pytest.mark.parametrize(("launcher", "target"), [
    ("joblib", "hydra_plugins.hydra_joblib_launcher.joblib_launcher.JoblibLauncher"),
    ("slurm", "hydra_plugins.hydra_submitit_launcher.submitit_launcher.SlurmLauncher"),
])
def test_launcher_presets_select_the_hydra_launcher_plugin(launcher: str, target: str) -> None:
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose("config", overrides=[SEARCHPATH, "+experiment=tiny_a", f"launcher={launcher}"],
                      return_hydra_config=True)
    assert cfg.hydra.launcher._target_ == target


def test_ddp_trainer_extends_the_default_one() -> None:
    cfg = composed("+experiment=tiny_a", "trainer=ddp", "epochs=3")
    assert cfg.trainer.strategy.startswith("ddp") and cfg.trainer.max_epochs == 3
    assert cfg.trainer.gradient_clip_val == 1.0  # inherited from trainer/default.yaml
