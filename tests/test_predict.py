"""``loki_exp.predict``: same windows and forecasts as the training data flow, world coordinates,
the bundled model, bundling a run, and clear errors for bad folders and checkpoints."""

from __future__ import annotations

import fnmatch
import json
import os
import shutil
import subprocess
import sys
import tomllib
from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest
import torch

from loki_exp.data import schema
from loki_exp.data.batch import SceneSample, collate_scenes
from loki_exp.data.errors import DataFormatError
from loki_exp.data.loki import load_scenes, load_tracks
from loki_exp.data.windows import build_samples
from loki_exp.predict import (
    BUNDLE_ROOT, CARD_FILE, DEFAULT_BUNDLE, MAX_BUNDLE_BYTES, WEIGHTS_FILE, Predictor, PredictError, bundle,
    load_predictor, main, observed_windows, predict_scenario, read_scenario,
)
from loki_fixtures import straight, standard_root, write_scenario
from predict_support import TINY_RUN_OVERRIDES, finish_tiny_run

ROOT = Path(__file__).resolve().parents[1]
#: SceneSample fields that only training and scoring read (labels, loss masks, sampler weight).
LABEL_FIELDS = {"fut_intent", "has_loss", "category", "oversample_weight"}
AGENT_KEYS = {"track_id", "agent_class", "agent_type", "history", "samples", "most_likely", "intention"}


@pytest.fixture(scope="module")
def scenes(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return standard_root(tmp_path_factory.mktemp("loki"))


@pytest.fixture(scope="module")
def bundled() -> Predictor:
    return load_predictor()


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return finish_tiny_run(tmp_path_factory.mktemp("run") / "tiny")


def training_window(root: Path, predictor: Predictor, scenario: str, anchor: int) -> SceneSample:
    tables = load_scenes(root)
    samples = build_samples(tables.tracks, tables.road_points, predictor.windows, scenarios=[scenario])
    return next(s for s in samples if s.anchor_frame == anchor)


# ------------------------------------------------------------------- same data flow as training
def test_prediction_window_has_the_inputs_of_the_training_window(scenes: Path, bundled: Predictor) -> None:
    """Every field a model may read equals the window builder's (a new SceneSample field fails here)."""
    name, tables = read_scenario(scenes / "scenario_000")
    mine = observed_windows(tables, name, bundled.windows, 17)[0].sample
    theirs = training_window(scenes, bundled, "scenario_000", 17)
    assert mine.track_ids == ("car-a", "car-c", "car-e", "ped-b")  # truck-d left at frame 16
    for field in fields(SceneSample):
        if field.name in LABEL_FIELDS:
            continue
        a, b = getattr(mine, field.name), getattr(theirs, field.name)
        if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
            np.testing.assert_array_equal(a, b, err_msg=field.name)
        else:
            assert a == b, field.name


def test_predictions_equal_the_models_own_predict_on_the_same_window(scenes: Path, bundled: Predictor) -> None:
    result = predict_scenario(scenes / "scenario_000", bundled, anchor=19, samples=6, seed=5)
    sample = training_window(scenes, bundled, "scenario_000", 19)
    batch = collate_scenes([sample], bundled.agent_radius, bundled.road_radius)
    torch.manual_seed(5)
    many = bundled.model.predict(batch, 6)
    one = bundled.model.predict(batch, 1)
    agents = result["predictions"][0]["agents"]
    assert result["predictions"][0]["anchor_frame"] == 19
    assert [a["track_id"] for a in agents] == list(sample.track_ids)
    got = np.array([a["samples"] for a in agents], dtype=np.float32)  # [A, N, T, 2]
    np.testing.assert_array_equal(got, many.traj.transpose(0, 1).numpy())
    np.testing.assert_array_equal(np.array([a["most_likely"] for a in agents], dtype=np.float32), one.traj[0].numpy())
    assert not np.array_equal(got[:, 0], got[:, 1])  # N samples really differ
    for a, agent in enumerate(agents):
        is_vehicle = agent["agent_type"] == "vehicle"
        logits = (one.vehicle_intent_logits if is_vehicle else one.pedestrian_intent_logits)[0, a]
        assert agent["intention"]["classes"] == list(schema.VEHICLE_INTENTS if is_vehicle else schema.PEDESTRIAN_INTENTS)
        np.testing.assert_allclose(agent["intention"]["probs"], logits.softmax(-1).numpy(), rtol=1e-6)
    other_seed = predict_scenario(scenes / "scenario_000", bundled, anchor=19, samples=6, seed=6)
    assert other_seed["predictions"][0]["agents"][0]["samples"] != agents[0]["samples"]
    assert other_seed["predictions"][0]["agents"][0]["most_likely"] == agents[0]["most_likely"]  # z = 0


def test_history_is_the_load_tracks_rows_in_world_coordinates(scenes: Path, bundled: Predictor) -> None:
    tracks = load_tracks(scenes).set_index(["scenario", "track_id", "frame"])
    result = predict_scenario(scenes / "scenario_000", bundled, anchor=18, samples=2)
    car_c = next(a for a in result["predictions"][0]["agents"] if a["track_id"] == "car-c")
    assert car_c["history"][0] is None  # frame 4: car-c appears at frame 5
    for frame, point in zip(range(5, 19), car_c["history"][1:]):
        assert point == tracks.loc[("scenario_000", "car-c", frame), ["x", "y"]].tolist()
    last = predict_scenario(scenes / "scenario_000", bundled, samples=2)["predictions"][0]
    car_a = next(a for a in last["agents"] if a["track_id"] == "car-a")
    assert last["anchor_frame"] == 44 and car_a["agent_class"] == "Car" and car_a["agent_type"] == "vehicle"
    # the fixture's world track: x = 8 m/s * 0.2 s * frame, y = 3.5, seen from a rolling, turning ego
    np.testing.assert_allclose(car_a["history"], [[1.6 * f, 3.5] for f in range(30, 45)], atol=1e-6)


def test_json_has_the_documented_structure(scenes: Path, bundled: Predictor) -> None:
    result = predict_scenario(scenes / "scenario_002", bundled, samples=3)
    assert set(result) == {"scenario", "model", "checkpoint", "dt", "predictions"}
    assert result["scenario"] == "scenario_002" and result["dt"] == pytest.approx(0.2)
    assert result["model"] == DEFAULT_BUNDLE and result["checkpoint"] == str(BUNDLE_ROOT / DEFAULT_BUNDLE / WEIGHTS_FILE)
    (prediction,) = result["predictions"]
    assert set(prediction) == {"anchor_frame", "agents"} and prediction["anchor_frame"] == 40
    (bus,) = prediction["agents"]
    assert set(bus) == AGENT_KEYS and bus["track_id"] == "bus-h" and bus["agent_class"] == "Bus"
    assert np.shape(bus["history"]) == (15, 2) and np.shape(bus["samples"]) == (3, 25, 2)
    assert np.shape(bus["most_likely"]) == (25, 2) and np.shape(bus["intention"]["probs"]) == (25, 8)
    np.testing.assert_allclose(np.sum(bus["intention"]["probs"], axis=1), 1.0, rtol=1e-5)
    json.dumps(result, allow_nan=False)  # strict JSON


def test_anchor_all_and_frame_agree_and_short_folders_still_predict(scenes: Path, bundled: Predictor) -> None:
    every = predict_scenario(scenes / "scenario_000", bundled, anchor="all", samples=2)
    assert [p["anchor_frame"] for p in every["predictions"]] == list(range(14, 45))
    at_19 = predict_scenario(scenes / "scenario_000", bundled, anchor="19", samples=2)["predictions"][0]
    same_anchor = every["predictions"][19 - 14]
    assert same_anchor["anchor_frame"] == 19
    for key in ("track_id", "history"):
        assert [a[key] for a in same_anchor["agents"]] == [a[key] for a in at_19["agents"]]
    # the z = 0 forecast does not depend on the draws; 31 scenes in one batch round differently than one
    np.testing.assert_allclose([a["most_likely"] for a in same_anchor["agents"]],
                               [a["most_likely"] for a in at_19["agents"]], atol=1e-4)
    # scenario_001 has 30 frames: too short for a training window (40), long enough to predict from
    short = predict_scenario(scenes / "scenario_001", bundled, samples=2)["predictions"][0]
    assert short["anchor_frame"] == 29 and [a["track_id"] for a in short["agents"]] == ["bike-f", "ped-g"]


def test_the_cli_writes_the_json_and_the_plot(scenes: Path, bundled: Predictor, tmp_path: Path) -> None:
    out, png = tmp_path / "preds.json", tmp_path / "bev.png"
    assert main([str(scenes / "scenario_000"), "--anchor", "16", "--samples", "3", "--out", str(out),
                 "--plot", str(png)]) == 0
    assert json.loads(out.read_text()) == predict_scenario(scenes / "scenario_000", bundled, anchor=16, samples=3)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


# ------------------------------------------------------------------------------------- errors
def expect_cli_error(capsys: pytest.CaptureFixture, *args: str) -> str:
    assert main(list(args)) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ")
    return err


def test_bad_folders_are_clear_errors(scenes: Path, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    assert "no such scenario folder" in expect_cli_error(capsys, str(tmp_path / "missing"))
    err = expect_cli_error(capsys, str(scenes))
    assert "a folder of scenarios" in err and "scenario_000" in err
    (tmp_path / "empty").mkdir()
    with pytest.raises(DataFormatError, match="no label3d_XXXX.txt files"):
        predict_scenario(tmp_path / "empty")
    broken = tmp_path / "copy" / "scenario_002"
    shutil.copytree(scenes / "scenario_002", broken)
    (broken / "label" / "label3d_0010.txt").write_text("not a label line\n")
    with pytest.raises(DataFormatError) as info:
        predict_scenario(broken)
    assert str(info.value).startswith(str(broken / "label" / "label3d_0010.txt"))  # the user's file, not a link


def test_a_too_short_folder_says_how_many_frames_it_has_and_needs(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    folder = write_scenario(tmp_path, "scenario_009", 10, [straight("car-z", "Car", range(10), (0.0, 0.0), (5.0, 0.0))])
    assert "scenario_009: 10 frames; a prediction needs at least 15" in expect_cli_error(capsys, str(folder))


def test_an_anchor_without_history_is_an_error(scenes: Path, bundled: Predictor) -> None:
    with pytest.raises(PredictError, match="anchor frame 5 of .*expected a frame from 14 to 44"):
        predict_scenario(scenes / "scenario_000", bundled, anchor=5)
    with pytest.raises(PredictError, match="expected a frame number, 'last' or 'all'"):
        predict_scenario(scenes / "scenario_000", bundled, anchor="first")


def test_wrong_checkpoints_are_clear_errors(scenes: Path, tiny_run: Path, tmp_path: Path,
                                            capsys: pytest.CaptureFixture) -> None:
    junk = tmp_path / "junk.ckpt"
    junk.write_bytes(b"not a checkpoint")
    scenario = str(scenes / "scenario_000")
    assert "not a PyTorch checkpoint" in expect_cli_error(capsys, scenario, "--checkpoint", str(junk))
    # a LOKI bundle whose weights are another model's (the tiny run's)
    mixed = tmp_path / "mixed"
    shutil.copytree(BUNDLE_ROOT / DEFAULT_BUNDLE, mixed)
    shutil.copy(bundle(tiny_run, tmp_path / "tiny_bundle") / WEIGHTS_FILE, mixed / WEIGHTS_FILE)
    err = expect_cli_error(capsys, scenario, "--checkpoint", str(mixed))
    assert "does not match the model of its config (loki_exp.models.loki.LokiModel)" in err
    assert "unexpected weights 7 (e.g. correction.bias, correction.weight, mean_speed)" in err
    assert "not the output folder of a loki_exp run" in expect_cli_error(capsys, scenario, "--run", str(tmp_path))
    with pytest.raises(PredictError, match="not both"):
        load_predictor(run=tiny_run, checkpoint=mixed)


def test_the_module_exits_with_code_2_on_bad_input(tmp_path: Path) -> None:
    proc = subprocess.run([sys.executable, "-m", "loki_exp.predict", str(tmp_path / "nowhere")], cwd=ROOT,
                          capture_output=True, text=True, timeout=120, env={**os.environ, "OMP_NUM_THREADS": "1"})
    assert proc.returncode == 2 and "no such scenario folder" in proc.stderr and proc.stdout == ""


# ------------------------------------------------------------------------------------ bundles
def test_bundle_of_a_run_predicts_as_the_run_and_records_its_card(scenes: Path, tiny_run: Path, tmp_path: Path) -> None:
    out = bundle(tiny_run, tmp_path / "b")
    state = torch.load(out / WEIGHTS_FILE, weights_only=True)
    assert set(state) == {"mean_speed", "correction.weight", "correction.bias", "vehicle_head.weight",
                          "vehicle_head.bias", "pedestrian_head.weight", "pedestrian_head.bias"}
    card = json.loads((out / CARD_FILE).read_text())
    metrics = json.loads((tiny_run / "metrics.json").read_text())
    assert card["training_command"] == "python -m loki_exp " + " ".join(TINY_RUN_OVERRIDES)
    assert card["test_metrics"]["test/N1/ADE/all"] == metrics["test/N1/ADE/all"]
    assert card["checkpoint"] == metrics["best_checkpoint"] and card["weights_bytes"] == (out / WEIGHTS_FILE).stat().st_size
    assert card["training_command"] in (out / "README.md").read_text()
    from_run = predict_scenario(scenes / "scenario_000", tiny_run, anchor=19, samples=4)
    from_bundle = predict_scenario(scenes / "scenario_000", checkpoint=out, anchor=19, samples=4)
    from_ckpt = predict_scenario(scenes / "scenario_000", checkpoint=tiny_run / metrics["best_checkpoint"], anchor=19, samples=4)
    assert from_run["checkpoint"] == from_ckpt["checkpoint"] == str(tiny_run / metrics["best_checkpoint"])
    assert from_run["model"] == "tiny_a" and from_run["predictions"][0]["agents"][0]["samples"] != []
    for other in (from_bundle, from_ckpt):
        assert {**other, "checkpoint": None} == {**from_run, "checkpoint": None}
    with pytest.raises(PredictError, match="a bundle may hold at most"):
        bundle(tiny_run, tmp_path / "too_big", max_bytes=100)
    assert not (tmp_path / "too_big").exists()


def test_the_bundled_model_is_small_documented_and_shipped_as_package_data() -> None:
    folder = BUNDLE_ROOT / DEFAULT_BUNDLE
    card = json.loads((folder / CARD_FILE).read_text())
    assert (folder / WEIGHTS_FILE).stat().st_size == card["weights_bytes"] <= MAX_BUNDLE_BYTES
    assert card["training_command"].startswith("python -m loki_exp +experiment=ours_ic_sg")
    assert card["test_metrics"]["test/N20/minADE/all"] > 0 and card["name"] == DEFAULT_BUNDLE
    patterns = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]["loki_exp"]
    for path in folder.iterdir():
        relative = str(path.relative_to(BUNDLE_ROOT.parent))
        assert any(fnmatch.fnmatch(relative, p) for p in patterns), f"{relative} is not package data"
