"""The on-disk cache of compiled Functions and model cores: where entries live, which ones a
run can still reach, and how the cache stays within its size.

Layout: ``<cache>/build-<id>/<name>-<digest><suffix>``, one folder per package build. The id
hashes the contents of every file of the package (its code and data determine every
entry), so an edited or upgraded package writes a new folder and no current key reaches
the old ones: :func:`prune` removes them. ``<cache>/scratch`` holds the files CasADi keeps
beside a loaded Function while it lives.

Size: after each new entry the cache is cut to ``TETHER_OCP_CACHE_MAX_MB`` (default
:data:`DEFAULT_MAX_MB`) by removing the least recently used entries; every load marks its
entry used (its modification time).

Concurrent processes (Dask workers, two shells) share a cache safely:

* an entry is written to a temporary file and renamed into place (:func:`stored`): a
  reader sees the whole file or none;
* a process marks an entry used (:func:`claim`) before it loads it, and no process evicts
  an entry used within the last :data:`IN_USE_S`: a file another process is about to load
  stays;
* removing an open or loaded file is harmless on POSIX (the reader keeps it), and a reader
  that finds its entry gone builds it again.

Environment:
    TETHER_OCP_CACHE          the cache directory (default ~/.cache/tether_ocp);
    TETHER_OCP_CACHE_MAX_MB   its size cap in MB (default 1000; 0: no cap).
"""

from __future__ import annotations

import hashlib
import os
import shutil
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

DEFAULT_MAX_MB = 1000.0
"""The cache's size cap, MB, unless ``TETHER_OCP_CACHE_MAX_MB`` says otherwise."""

IN_USE_S = 60.0
"""An entry used (written or claimed) this recently, s, is never evicted: another process
may be loading it."""

_PACKAGE = Path(__file__).resolve().parents[1]


class CacheError(ValueError):
    """The cache's settings are not valid; the message names the setting and the rule."""
_TEMPORARY = ".tmp"


def cache_dir() -> Path:
    """Where the cache lives (``TETHER_OCP_CACHE``, default ~/.cache/tether_ocp)."""
    return Path(os.environ.get("TETHER_OCP_CACHE", Path.home() / ".cache" / "tether_ocp"))


def build_dir() -> Path:
    """The folder of this package build's entries."""
    return cache_dir() / f"build-{package_build()}"


@lru_cache(maxsize=1)
def package_build() -> str:
    """A hash of the contents of every file of the package (4 ms): what every entry depends
    on beyond its own key."""
    digest = hashlib.sha256()
    for folder, subfolders, names in os.walk(_PACKAGE):
        subfolders[:] = sorted(name for name in subfolders if name != "__pycache__")
        for name in sorted(names):
            path = Path(folder, name)
            digest.update(str(path.relative_to(_PACKAGE)).encode() + b"\0")
            digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def max_bytes() -> float:
    """The size cap in bytes (inf: none), from ``TETHER_OCP_CACHE_MAX_MB``."""
    text = os.environ.get("TETHER_OCP_CACHE_MAX_MB")
    try:
        megabytes = DEFAULT_MAX_MB if text is None else float(text)
    except ValueError:
        raise CacheError(f"TETHER_OCP_CACHE_MAX_MB = {text!r}: must be a number of MB "
                         "(0 for no cap)") from None
    if not megabytes >= 0:
        raise CacheError(f"TETHER_OCP_CACHE_MAX_MB = {text!r}: must be >= 0 (0 for no cap)")
    return float("inf") if megabytes == 0 else megabytes * 1e6


@contextmanager
def stored(path: Path) -> Iterator[Path]:
    """A temporary file beside ``path`` to write, moved onto ``path`` when the block ends
    (atomic: a concurrent reader sees the whole file or none; removed if the block fails);
    then the cache is cut to its cap (:func:`evict`)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(f"{path.name}.{os.getpid()}{_TEMPORARY}")
    try:
        yield partial
    except BaseException:
        partial.unlink(missing_ok=True)
        raise
    partial.replace(path)
    evict()


def claim(path: Path) -> bool:
    """Mark an entry used now (for the LRU order and :data:`IN_USE_S`); False if it is not
    there (never written, or evicted: build it)."""
    try:
        os.utime(path)
    except FileNotFoundError:
        return False
    return True


@dataclass(frozen=True)
class Entry:
    """A cache file: its path, size (bytes) and last use (modification time, s since the
    epoch)."""

    path: Path
    size: int
    used: float


def entries() -> list[Entry]:
    """Every entry of the cache, of every build (temporary and scratch files excluded)."""
    found = []
    root = cache_dir()
    if not root.is_dir():
        return found
    for folder in root.iterdir():
        if folder.name == "scratch":
            continue
        for path in (folder.iterdir() if folder.is_dir() else [folder]):
            if path.name.endswith(_TEMPORARY) or not path.is_file():
                continue
            try:
                stat = path.stat()
            except FileNotFoundError:  # removed meanwhile by another process
                continue
            found.append(Entry(path, stat.st_size, stat.st_mtime))
    return found


def evict(limit: float | None = None) -> list[Entry]:
    """Remove the least recently used entries until the cache holds at most ``limit`` bytes
    (default :func:`max_bytes`), never one used within :data:`IN_USE_S`; the removed."""
    limit = max_bytes() if limit is None else limit
    found = entries()
    total = sum(entry.size for entry in found)
    removed = []
    recent = time.time() - IN_USE_S
    for entry in sorted(found, key=lambda e: e.used):
        if total <= limit:
            break
        if entry.used > recent:
            continue
        entry.path.unlink(missing_ok=True)
        total -= entry.size
        removed.append(entry)
    return removed


@dataclass(frozen=True)
class CacheInfo:
    """What :func:`info` reports."""

    directory: Path
    size_bytes: int
    entries: int
    oldest_use: float | None
    current_build_bytes: int
    current_build_entries: int
    other_builds: int
    max_bytes: float


def info() -> CacheInfo:
    """The cache's size and entries, its oldest (least recently used) entry's last use,
    this build's share, and the cap."""
    found = entries()
    current = build_dir()
    mine = [e for e in found if e.path.parent == current]
    builds = {e.path.parent for e in found if e.path.parent.name.startswith("build-")}
    return CacheInfo(cache_dir(), sum(e.size for e in found), len(found),
                     min((e.used for e in found), default=None), sum(e.size for e in mine),
                     len(mine), len(builds - {current}), max_bytes())


def prune() -> list[Path]:
    """Remove what no current key can reach: other package builds' folders and files outside
    any build folder (an older layout), temporary files left by a failed write and scratch
    files a day old; the removed paths."""
    root, current = cache_dir(), build_dir()
    removed: list[Path] = []
    if not root.is_dir():
        return removed
    stale = time.time() - 86400.0
    for path in root.iterdir():
        if path == current:
            removed += _remove_if(path.glob(f"*{_TEMPORARY}"), stale)
        elif path.name == "scratch":
            removed += _remove_if(path.iterdir(), stale)
        else:
            _remove(path)
            removed.append(path)
    return removed


def clear() -> None:
    """Remove the whole cache."""
    shutil.rmtree(cache_dir(), ignore_errors=True)


def _remove_if(paths, older_than: float) -> list[Path]:
    removed = []
    for path in paths:
        try:
            if path.stat().st_mtime < older_than:
                _remove(path)
                removed.append(path)
        except FileNotFoundError:
            continue
    return removed


def _remove(path: Path) -> None:
    if path.is_dir():
        shutil.rmtree(path, ignore_errors=True)
    else:
        path.unlink(missing_ok=True)
