"""SynthSource: generates its preset once into the cache, atomically, and reads it with LOKI's reader."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from loki_exp.data.sumo import source
from loki_exp.data.sumo.generate import MANIFEST
from loki_exp.data.sumo.source import SynthSource, ensure_generated, generator_fingerprint

WINDOWS = dict(obs_len=15, pred_len=25, stride=5, intent_horizon=4, val_fraction=0.25, test_fraction=0.25,
               split_seed=0)


@pytest.fixture
def counting_generate(monkeypatch: pytest.MonkeyPatch, tmp_path: Path):
    """Replace the simulation by a cheap stand-in that writes a manifest and one marker file."""
    calls: list[tuple[str, int]] = []

    def fake(preset: str, out: Path, seed: int, jobs: int = 1) -> list:
        calls.append((preset, seed))
        out.mkdir(parents=True)
        (out / "scenario_000").mkdir()
        (out / MANIFEST).write_text(json.dumps({"preset": preset, "seed": seed}))
        return []

    monkeypatch.setattr(source, "generate", fake)
    return calls


def test_generates_once_then_reuses(tmp_path: Path, counting_generate: list) -> None:
    first = ensure_generated("tiny", 3, tmp_path)
    assert first == tmp_path / "synth" / "tiny-seed3"
    assert json.loads((first / MANIFEST).read_text())["generator"] == generator_fingerprint()
    assert ensure_generated("tiny", 3, tmp_path) == first
    assert counting_generate == [("tiny", 3)]
    assert [p.name for p in (tmp_path / "synth").iterdir()] == ["tiny-seed3"]  # no temp folder left


def test_a_traffic_draw_is_generated_on_the_networks_of_its_seed(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The draw's folder is its own; the networks come from seed's manifest, which is generated first."""
    calls: list[tuple] = []

    def fake(preset: str, out: Path, seed: int, jobs: int = 1, traffic_seed=None, networks=None) -> list:
        calls.append((preset, seed, traffic_seed, networks))
        out.mkdir(parents=True)
        (out / "scenario_000").mkdir()
        specs = [{"kind": "grid", "seed": 10 + seed}, {"kind": "spider", "seed": 20 + seed}]
        (out / MANIFEST).write_text(json.dumps({"preset": preset, "seed": seed, "networks": [
            {"index": i, "spec": spec} for i, spec in enumerate(specs)]}))
        return []

    monkeypatch.setattr(source, "generate", fake)
    folder = ensure_generated("tiny", 3, tmp_path, traffic_seed=2)
    assert folder == tmp_path / "synth" / "tiny-seed3-traffic2"
    seed3 = [{"kind": "grid", "seed": 13}, {"kind": "spider", "seed": 23}]
    assert calls == [("tiny", 3, None, None), ("tiny", 3, 2, seed3)]
    assert ensure_generated("tiny", 3, tmp_path, traffic_seed=2) == folder and len(calls) == 2  # cached
    assert SynthSource("tiny", 3, tmp_path, WINDOWS, traffic_seed=2).root == folder
    assert sorted(p.name for p in (tmp_path / "synth").iterdir()) == ["tiny-seed3", "tiny-seed3-traffic2"]


def test_half_written_or_stale_folders_are_regenerated(tmp_path: Path, counting_generate: list) -> None:
    final = tmp_path / "synth" / "tiny-seed0"
    (final / "scenario_000").mkdir(parents=True)  # an interrupted copy without a manifest
    ensure_generated("tiny", 0, tmp_path)
    (final / MANIFEST).write_text(json.dumps({"generator": "old-code"}))
    ensure_generated("tiny", 0, tmp_path)
    assert counting_generate == [("tiny", 0), ("tiny", 0)]


def test_failed_generation_leaves_nothing_behind(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def broken(preset: str, out: Path, seed: int, jobs: int = 1) -> list:
        out.mkdir(parents=True)
        (out / "scenario_000").mkdir()
        raise RuntimeError("simulation failed")

    monkeypatch.setattr(source, "generate", broken)
    with pytest.raises(RuntimeError, match="simulation failed"):
        ensure_generated("tiny", 0, tmp_path)
    assert list((tmp_path / "synth").iterdir()) == []


def test_unknown_preset_and_missing_cache_dir_fail_clearly(tmp_path: Path) -> None:
    with pytest.raises(KeyError, match="unknown benchmark preset 'huge'"):
        ensure_generated("huge", 0, tmp_path)
    with pytest.raises(ValueError, match="cache_dir"):
        SynthSource("tiny", 0, None, WINDOWS)


def test_synth_source_reads_the_generated_tiny_preset(tmp_path: Path) -> None:
    src = SynthSource("tiny", 0, tmp_path, WINDOWS)
    samples = [s for split in ("train", "val", "test") for s in src.load(split)]
    assert samples, "tiny should give at least one 8 s window"
    assert sum(int(s.is_target.sum()) for s in samples) > 0
    assert (tmp_path / "synth" / "tiny-seed0" / "scenario_000").is_dir()


def test_extra_train_seeds_join_training_only(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Every split of an extra seed is trained on; validation and test stay the evaluated seed's."""
    monkeypatch.setattr(SynthSource, "_load_own", lambda self, split: [f"{self.seed}/{split}"])
    src = SynthSource("tiny", 0, tmp_path, WINDOWS, extra_train_seeds=[1, 2])
    assert src.load("train") == ["0/train", "1/train", "1/val", "1/test", "2/train", "2/val", "2/test"]
    assert src.load("val") == ["0/val"] and src.load("test") == ["0/test"]
    assert SynthSource("tiny", 0, tmp_path, WINDOWS).load("train") == ["0/train"]
    with pytest.raises(ValueError, match="exclude the evaluated preset's seed 0"):
        SynthSource("tiny", 0, tmp_path, WINDOWS, extra_train_seeds=[1, 0])
    with pytest.raises(ValueError, match="distinct"):
        SynthSource("tiny", 0, tmp_path, WINDOWS, extra_train_seeds=[1, 1])


def test_extra_train_traffic_seeds_are_traffic_draws_on_the_same_networks(tmp_path: Path,
                                                                          monkeypatch: pytest.MonkeyPatch) -> None:
    """Every split of an extra traffic draw (seed 0's networks) is trained on; validation and test stay
    seed 0's own scenarios; a draw cannot be both trained on and read as the source's scenarios."""
    monkeypatch.setattr(SynthSource, "_load_own", lambda self, split: [f"{self.name}/{split}"])
    src = SynthSource("tiny", 0, tmp_path, WINDOWS, extra_train_seeds=[1], extra_train_traffic_seeds=[2])
    assert src.load("train") == ["seed 0/train", "seed 1/train", "seed 1/val", "seed 1/test",
                                 "seed 0, traffic 2/train", "seed 0, traffic 2/val", "seed 0, traffic 2/test"]
    assert src.load("val") == ["seed 0/val"] and src.load("test") == ["seed 0/test"]
    with pytest.raises(ValueError, match="exclude the traffic draw"):
        SynthSource("tiny", 0, tmp_path, WINDOWS, traffic_seed=2, extra_train_traffic_seeds=[2])
    with pytest.raises(ValueError, match="distinct"):
        SynthSource("tiny", 0, tmp_path, WINDOWS, extra_train_traffic_seeds=[2, 2])



@pytest.mark.parametrize("edited, changes", [("generate.py", True), ("demand.py", True), ("source.py", False)])
def test_fingerprint_covers_the_generator_not_its_loader(monkeypatch: pytest.MonkeyPatch, edited: str,
                                                        changes: bool) -> None:
    """Editing a simulation module changes the fingerprint; editing the loader module does not."""
    before = generator_fingerprint()
    read_bytes = Path.read_bytes
    monkeypatch.setattr(Path, "read_bytes",
                        lambda self: read_bytes(self) + (b"# edited" if self.name == edited else b""))
    assert (generator_fingerprint() != before) is changes
