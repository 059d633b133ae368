"""The sample cache: hits, stale and corrupt entries rebuilt with a warning, nothing from a failed build."""

from __future__ import annotations

import logging
import os
import shutil
from pathlib import Path

import pytest

from loki_exp.data import cache as cache_module
from loki_exp.data.cache import cache_path, cached, code_version, file_fingerprints, tree_fingerprint
from loki_exp.data.errors import DataFormatError
from loki_exp.data.loki import LokiSource
from loki_exp.data.windows import WindowConfig

from loki_fixtures import straight, write_scenario


class Builder:
    """Counts calls, so a test sees whether the cache was used."""

    def __init__(self, value: object) -> None:
        self.value, self.calls = value, 0

    def __call__(self) -> object:
        self.calls += 1
        return self.value


def test_second_call_is_a_hit(tmp_path: Path) -> None:
    build = Builder({"a": [1, 2, 3]})
    assert cached({"k": 1}, build, tmp_path) == {"a": [1, 2, 3]}
    assert cached({"k": 1}, build, tmp_path) == {"a": [1, 2, 3]}
    assert build.calls == 1
    assert cached({"k": 2}, build, tmp_path) and build.calls == 2  # another key, another entry
    assert sorted(p.name for p in tmp_path.glob("*.pkl")) == sorted(
        [cache_path({"k": 1}, tmp_path).name, cache_path({"k": 2}, tmp_path).name])


def test_stale_named_entry_is_replaced(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    cached({"files": 1}, Builder("old"), tmp_path, name="slot")
    with caplog.at_level(logging.WARNING):
        assert cached({"files": 2}, Builder("new"), tmp_path, name="slot") == "new"
    assert "is stale" in caplog.text and "rebuilding" in caplog.text
    assert [p.name for p in tmp_path.glob("*.pkl")] == ["slot.pkl"]
    assert cached({"files": 2}, Builder("unused"), tmp_path, name="slot") == "new"


@pytest.mark.parametrize("damage", ["flip", "truncate", "header", "empty"])
def test_corrupt_entry_is_rebuilt(tmp_path: Path, damage: str, caplog: pytest.LogCaptureFixture) -> None:
    cached({"k": 1}, Builder(list(range(100))), tmp_path)
    path = cache_path({"k": 1}, tmp_path)
    data = bytearray(path.read_bytes())
    if damage == "flip":
        data[-5] ^= 0xFF
    elif damage == "truncate":
        data = data[:-10]
    elif damage == "header":
        data = data.replace(b'"sha256"', b'"sha000"')
    else:
        data = bytearray()
    path.write_bytes(bytes(data))
    build = Builder(["rebuilt"])
    with caplog.at_level(logging.WARNING):
        assert cached({"k": 1}, build, tmp_path) == ["rebuilt"]
    assert "corrupt" in caplog.text and build.calls == 1
    assert cached({"k": 1}, Builder("unused"), tmp_path) == ["rebuilt"]  # the rewritten entry is valid


def test_failed_build_writes_nothing(tmp_path: Path) -> None:
    def fail() -> None:
        raise DataFormatError("x.txt", 3, "something", "something else")

    with pytest.raises(DataFormatError):
        cached({"k": 1}, fail, tmp_path / "cache")
    assert not list((tmp_path / "cache").glob("*.pkl"))  # at most the lock file


def test_code_version_follows_the_sources(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    package = tmp_path / "data"
    shutil.copytree(cache_module.DATA_PACKAGE, package, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(cache_module, "DATA_PACKAGE", package)
    code_version.cache_clear()
    try:
        before = code_version()
        (package / "datamodule.py").write_text((package / "datamodule.py").read_text() + "\n# changed\n")
        code_version.cache_clear()
        assert code_version() == before  # batches samples, builds none
        (package / "windows.py").write_text((package / "windows.py").read_text() + "\n# changed\n")
        code_version.cache_clear()
        assert code_version() != before
    finally:
        code_version.cache_clear()


# --------------------------------------------------------------------------- through LokiSource
def _root(tmp_path: Path, frames: int = 42) -> Path:
    root = tmp_path / "root"
    for i in range(3):
        write_scenario(root, f"scenario_{i:03d}", frames, [straight("c", "Car", range(frames), (0, 0), (5, 0))])
    return root


def test_loki_source_caches_and_sees_changed_files(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    root, cache_dir = _root(tmp_path), tmp_path / "cache"
    first = LokiSource(root, WindowConfig(), cache_dir)
    counts = [len(first.load(s)) for s in ("train", "val", "test")]
    assert sum(counts) == 9  # 3 scenarios x 3 anchors (14, 15, 16)
    assert len(list(cache_dir.glob("*.pkl"))) == 1
    with caplog.at_level(logging.INFO, logger="loki_exp.data.cache"):
        assert [len(LokiSource(root, WindowConfig(), cache_dir).load(s)) for s in ("train", "val", "test")] == counts
    assert "cache hit" in caplog.text
    # rewrite one scenario shorter: the fingerprint changes, the entry is stale and rebuilt
    shutil.rmtree(root / "scenario_000")
    write_scenario(root, "scenario_000", 41, [straight("c", "Car", range(41), (0, 0), (5, 0))])
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="loki_exp.data.cache"):
        again = LokiSource(root, WindowConfig(), cache_dir)
        assert sum(len(again.load(s)) for s in ("train", "val", "test")) == 8
    assert "stale" in caplog.text and len(list(cache_dir.glob("*.pkl"))) == 1


def test_failed_read_leaves_no_cache(tmp_path: Path) -> None:
    root, cache_dir = _root(tmp_path), tmp_path / "cache"
    odom = root / "scenario_001" / "odom_0010.txt"
    odom.write_text("1,2,3\n")
    with pytest.raises(DataFormatError, match="odom_0010.txt:1: 3 values"):
        LokiSource(root, WindowConfig(), cache_dir).load("train")
    assert not list(cache_dir.glob("*.pkl"))  # only the lock file, no entry


@pytest.mark.parametrize("name", ["../elsewhere", "sub/entry", ".hidden", ""])
def test_entry_names_cannot_leave_the_cache_folder(tmp_path: Path, name: str) -> None:
    with pytest.raises(ValueError, match="expected a plain file name inside the cache folder"):
        cached({"k": 1}, Builder(1), tmp_path / "cache", name=name)
    assert not (tmp_path / "elsewhere.pkl").exists()


def test_a_symlinked_entry_is_not_followed_but_replaced(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    """The payload is a pickle: only files of the cache folder itself are ever unpickled."""
    outside = tmp_path / "outside"
    outside.mkdir()
    cached({"k": 1}, Builder("planted"), outside, name="slot")  # a valid entry, but in another folder
    cache_dir = tmp_path / "cache"
    cache_dir.mkdir()
    (cache_dir / "slot.pkl").symlink_to(outside / "slot.pkl")
    with caplog.at_level(logging.WARNING):
        assert cached({"k": 1}, Builder("own"), cache_dir, name="slot") == "own"
    assert "is a symlink; not followed" in caplog.text
    assert not (cache_dir / "slot.pkl").is_symlink()  # replaced by a real entry of the cache folder
    assert cached({"k": 1}, Builder("unused"), outside, name="slot") == "planted"  # the other file untouched


def test_file_fingerprints_change_with_any_file_and_not_with_the_spelling_of_a_path(tmp_path: Path) -> None:
    folder = tmp_path / "scenario_000"
    folder.mkdir()
    files = [folder / f"label3d_{i:04d}.txt" for i in (0, 2)]
    for f in files:
        f.write_text("x")
    first = file_fingerprints(files)
    assert first["files"] == 2 and len(first["sha256"]) == 64
    (tmp_path / "link").symlink_to(folder)  # the same files through a symlinked folder
    assert file_fingerprints([tmp_path / "link" / f.name for f in files]) == first
    assert file_fingerprints(files[:1]) != first  # a file fewer
    files[1].write_text("xy")  # rewritten, another size
    assert file_fingerprints(files) != first
    files[1].write_text("x")
    os.utime(files[1], ns=(1, 1))  # same size, another mtime
    assert file_fingerprints(files) != first


def test_tree_fingerprint_sees_files_in_sub_folders_and_ignores_the_listing_order(tmp_path: Path) -> None:
    scenario = tmp_path / "scenario_000"
    (scenario / "label").mkdir(parents=True)
    for name in ("odom_0000.txt", "label/label3d_0000.txt", "label/label2d_0000.json"):
        (scenario / name).write_text("x")
    first = tree_fingerprint([scenario])
    assert first["files"] == 3
    assert tree_fingerprint([tmp_path / "." / "scenario_000"]) == first  # another spelling of the folder
    (scenario / "label" / "label3d_0000.txt").write_text("xy")  # a file two levels down rewritten
    assert tree_fingerprint([scenario]) != first
    (scenario / "label" / "label3d_0000.txt").write_text("x")
    os.utime(scenario / "label" / "label3d_0000.txt", ns=(5, 5))
    changed = tree_fingerprint([scenario])
    assert changed != first
    (scenario / "label" / "label3d_0002.txt").write_text("x")  # a file added
    assert tree_fingerprint([scenario])["files"] == 4
