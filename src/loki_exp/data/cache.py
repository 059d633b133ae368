"""A verified on-disk cache of processed samples (any picklable value), shared by every reader.

An entry is keyed by what produced it: the caller's ``key_parts`` (source file fingerprints, the
config) plus the code version (a hash of the ``loki_exp.data`` sources), so a changed file, setting
or reader rebuilds it. Entries are written atomically (temporary file + ``os.replace``) and checked
on read (stored key and SHA-256 of the payload): a stale or corrupt entry is rebuilt with a
warning, never trusted, and nothing is written when the build fails.

File layout: a magic line, one JSON header line ``{"key", "sha256", "size"}``, the pickle payload.

Concurrency: every lookup-and-build of an entry holds an inter-process lock
(``<cache_dir>/.locks/<entry>.lock``, the ``filelock`` package), so two processes that miss the same entry (a ``launcher=joblib`` sweep
from an empty cache, a second terminal) build it once: the second waits, then reads the first's
entry. Safety: the payload is a pickle, so entries are only ever read from the configured cache
folder (:func:`cache_path` refuses names that leave it, and a symlinked entry is rebuilt, never
followed).
"""

from __future__ import annotations

import functools
import hashlib
import json
import logging
import os
import pickle
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator, TypeVar

from filelock import FileLock, Timeout

log = logging.getLogger(__name__)

T = TypeVar("T")
MAGIC = b"loki-exp sample cache v1\n"
DATA_PACKAGE = Path(__file__).resolve().parent
#: ``loki_exp.data`` modules that batch cached samples but never build them: an edit of one would
#: otherwise rebuild every user's cache (and a running sweep of older code would rebuild it back).
NOT_BUILDING_SAMPLES = ("datamodule.py",)


@functools.lru_cache(maxsize=1)
def code_version() -> str:
    """SHA-256 over the ``loki_exp.data`` source files (names and bytes), sub-packages included,
    except :data:`NOT_BUILDING_SAMPLES`."""
    digest = hashlib.sha256()
    for path in sorted(p for p in DATA_PACKAGE.rglob("*.py") if p.relative_to(DATA_PACKAGE).as_posix()
                       not in NOT_BUILDING_SAMPLES):
        digest.update(path.relative_to(DATA_PACKAGE).as_posix().encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


def _fingerprint_line(folder: str, name: str, stat: os.stat_result) -> str:
    """What a file contributes to a fingerprint: resolved path, size, mtime."""
    return f"{folder}/{name}\0{stat.st_size}\0{stat.st_mtime_ns}\n"


def file_fingerprints(paths: Iterable[Path]) -> dict[str, Any]:
    """The number of files and one SHA-256 over each file's (path, size, mtime_ns): cheap, and any
    rewrite, addition or removal of a source file changes it. Each folder is resolved once (not
    each file: 122,011 ``resolve`` calls took most of a warm load at LOKI's scale), and one digest
    instead of a list keeps the entry's key, and the header it is stored in, small."""
    digest, folders, count = hashlib.sha256(), {}, 0
    for path in map(Path, paths):
        folder = folders.get(path.parent)
        if folder is None:
            folder = folders[path.parent] = str(path.parent.resolve())
        digest.update(_fingerprint_line(folder, path.name, os.stat(path)).encode())
        count += 1
    return {"files": count, "sha256": digest.hexdigest()}


def tree_fingerprint(folders: Iterable[Path]) -> dict[str, Any]:
    """:func:`file_fingerprints` of every file under ``folders`` (recursively, in sorted order), from
    directory listings: at LOKI's scale (122,011 files) this is what a warm load costs, so no
    ``Path`` per file. It covers whatever a reader of those folders could read."""
    digest, count = hashlib.sha256(), 0
    pending = [os.path.realpath(folder) for folder in folders]
    while pending:
        folder = pending.pop(0)
        with os.scandir(folder) as listing:
            entries = sorted(listing, key=lambda e: e.name)
        lines, subfolders = [], []
        for entry in entries:
            if entry.is_dir():
                subfolders.append(os.path.realpath(entry.path))
            else:
                lines.append(_fingerprint_line(folder, entry.name, entry.stat()))
        digest.update("".join(lines).encode())
        count += len(lines)
        pending[:0] = subfolders  # depth first, in name order
    return {"files": count, "sha256": digest.hexdigest()}


def cache_key(key_parts: dict[str, Any]) -> str:
    """Canonical JSON of the key parts plus the code version (what the stored entry must equal)."""
    return json.dumps({"parts": key_parts, "code_version": code_version()}, sort_keys=True, default=str)


class _Invalid(Exception):
    """Why a cache file cannot be used (the warning's text)."""


def _read_entry(path: Path, key: str) -> Any:
    with path.open("rb") as handle:
        if handle.readline() != MAGIC:
            raise _Invalid("corrupt (bad magic line)")
        try:
            header = json.loads(handle.readline())
            stored_key, checksum, size = header["key"], header["sha256"], header["size"]
        except (ValueError, KeyError, TypeError) as err:
            raise _Invalid(f"corrupt (bad header: {err})") from None
        if stored_key != key:
            raise _Invalid("stale (built from other files, settings or code)")
        payload = handle.read()
    if len(payload) != size or hashlib.sha256(payload).hexdigest() != checksum:
        raise _Invalid(f"corrupt (payload of {len(payload)} bytes fails its checksum)")
    try:
        return pickle.loads(payload)
    except Exception as err:  # a checksummed payload that does not unpickle: treat as corrupt
        raise _Invalid(f"corrupt (payload does not unpickle: {err})") from None


def _write_entry(path: Path, key: str, value: Any) -> None:
    payload = pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL)
    header = json.dumps({"key": key, "sha256": hashlib.sha256(payload).hexdigest(), "size": len(payload)})
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(MAGIC + header.encode() + b"\n" + payload)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def cache_path(key_parts: dict[str, Any], cache_dir: str | Path, name: str | None = None) -> Path:
    """Where an entry lives: ``<name>.pkl`` (one slot, a stale entry is replaced) or ``<key hash>.pkl``.

    ``name`` must be a plain file name: an entry outside ``cache_dir`` would be unpickled from a
    folder nobody configured.
    """
    if name is not None and (not name or name != Path(name).name or name.startswith(".")):
        raise ValueError(f"cache entry name {name!r}; expected a plain file name inside the cache folder")
    stem = name or hashlib.sha256(cache_key(key_parts).encode()).hexdigest()[:32]
    return Path(cache_dir) / f"{stem}.pkl"


LOCK_DIR = ".locks"


def lock_path(cache_dir: str | Path, name: str) -> Path:
    """The lock file of ``name`` (an entry or a generated folder): ``<cache_dir>/.locks/<name>.lock``."""
    return Path(cache_dir) / LOCK_DIR / f"{name}.lock"


@contextmanager
def interprocess_lock(path: Path, what: str) -> Iterator[None]:
    """Hold the lock file ``path`` (waiting, with a log line, while another process holds it).

    Where the lock file cannot be created (a read-only cache folder), the work goes on unlocked with
    a warning: the cache is an optimisation, never a reason to fail.
    """
    lock = FileLock(str(path))
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        try:
            lock.acquire(timeout=0)
        except Timeout:
            log.info("waiting for another process building %s (lock %s)", what, lock.lock_file)
            lock.acquire()
    except OSError as err:
        log.warning("cannot lock %s (%s); building %s without the inter-process lock", lock.lock_file, err, what)
        yield
        return
    try:
        yield
    finally:
        lock.release()


def cached(key_parts: dict[str, Any], build: Callable[[], T], cache_dir: str | Path, name: str | None = None) -> T:
    """The value stored under ``key_parts`` if a valid entry exists, else ``build()`` (then stored).

    ``key_parts`` must be JSON-serialisable (``str()`` is applied to anything else). With ``name``,
    the entry has a fixed file name, so rebuilding for new sources replaces the old entry. The
    lookup and the build hold the entry's inter-process lock (see the module docstring).
    """
    key = cache_key(key_parts)
    path = cache_path(key_parts, cache_dir, name)
    with interprocess_lock(lock_path(cache_dir, path.name), f"the sample cache {path}"):
        return _lookup_or_build(path, key, build)


def _lookup_or_build(path: Path, key: str, build: Callable[[], T]) -> T:
    if path.is_symlink():
        log.warning("cache %s is a symlink; not followed (entries are read from the cache folder only), rebuilding", path)
    elif path.exists():
        try:
            value = _read_entry(path, key)
            log.info("cache hit: %s", path)
            return value
        except _Invalid as why:
            log.warning("cache %s is %s; rebuilding", path, why)
        except OSError as err:
            log.warning("cache %s cannot be read (%s); rebuilding", path, err)
    value = build()  # raises on bad input: nothing is written
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        _write_entry(path, key, value)
        log.info("cache written: %s", path)
    except OSError as err:
        log.warning("cache %s cannot be written (%s); continuing without it", path, err)
    return value
