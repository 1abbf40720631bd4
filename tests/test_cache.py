"""The cache's hygiene: what `tether-ocp cache info|prune|clear` report and remove, the size
cap's least-recently-used eviction, and processes that write and evict at the same time."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from tether_ocp.cli import EXIT_ERROR, EXIT_OK, main
from tether_ocp.integrators import cache


@pytest.fixture
def folder(tmp_path, monkeypatch) -> Path:
    monkeypatch.setenv("TETHER_OCP_CACHE", str(tmp_path / "cache"))
    monkeypatch.delenv("TETHER_OCP_CACHE_MAX_MB", raising=False)
    return tmp_path / "cache"


def _file(path: Path, size: int, age_s: float = 0.0) -> Path:
    """A file of ``size`` bytes last used ``age_s`` ago."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(b"x" * size)
    used = time.time() - age_s
    os.utime(path, (used, used))
    return path


def _summary(capsys, *arguments) -> dict:
    assert main(["cache", *arguments, "--summary"]) == EXIT_OK
    return json.loads(capsys.readouterr().out)


def test_info_prune_and_clear(folder, capsys):
    day = 86400.0
    current = cache.build_dir()
    kept = [_file(current / "tension-a.casadi", 1000, 10.0),
            _file(current / "tether_idas-b.so", 2000, 3 * day),
            _file(current / "tether_idas-c.so.123.tmp", 50),  # a write under way elsewhere
            _file(folder / "scratch" / "jit_tmp1.c", 10)]  # a loaded Function's, alive
    gone = [_file(folder / "build-0123456789abcdef" / "model-d.casadi", 4000, day),
            _file(folder / "tension-e.casadi", 500, 2 * day),  # the layout before builds
            _file(current / "model-f.casadi.99.tmp", 70, 2 * day),  # a write that failed
            _file(folder / "scratch" / "jit_tmp0.c", 10, 2 * day)]
    info = _summary(capsys, "info")
    assert (info["entries"], info["size_bytes"]) == (4, 7500)  # no temporary, no scratch
    assert (info["current_build_entries"], info["current_build_bytes"]) == (2, 3000)
    assert info["other_builds"] == 1 and info["max_bytes"] == 1e9
    assert info["oldest_use_s"] == pytest.approx(time.time() - 3 * day, abs=5)

    pruned = _summary(capsys, "prune")
    assert sorted(pruned["removed"]) == sorted(str(p) for p in [gone[0].parent, *gone[1:]])
    assert all(path.exists() for path in kept) and not any(path.exists() for path in gone)
    info = _summary(capsys, "info")
    assert (info["entries"], info["other_builds"]) == (2, 0)

    assert main(["cache", "clear"]) == EXIT_OK
    assert not folder.exists()
    assert _summary(capsys, "info")["entries"] == 0


def test_the_cap_removes_the_least_recently_used(folder, monkeypatch):
    """Over the cap, the entries used longest ago go first; one claimed (about to be loaded,
    here by this process) or written within IN_USE_S stays, even if the cache then stays
    over the cap."""
    monkeypatch.setenv("TETHER_OCP_CACHE_MAX_MB", "0.0035")  # 3500 bytes
    current = cache.build_dir()
    old = {age: _file(current / f"entry-{age}.so", 1000, age) for age in (900, 800, 700, 600)}
    assert cache.claim(old[900])  # the oldest, used again now
    with cache.stored(current / "new.casadi") as partial:
        partial.write_bytes(b"y" * 1000)
    left = sorted(e.path.name for e in cache.entries())
    assert left == ["entry-600.so", "entry-900.so", "new.casadi"]  # 800 and 700 evicted
    monkeypatch.setenv("TETHER_OCP_CACHE_MAX_MB", "0.001")
    cache.evict()  # 600 goes; the claimed and the new one stay, 2000 bytes over the cap
    assert sorted(e.path.name for e in cache.entries()) == ["entry-900.so", "new.casadi"]
    assert not cache.claim(current / "entry-700.so")  # evicted: its reader builds it again


@pytest.mark.parametrize("value", ["-1", "lots"])
def test_a_bad_cap_is_one_line(folder, monkeypatch, capsys, value):
    monkeypatch.setenv("TETHER_OCP_CACHE_MAX_MB", value)
    assert main(["cache", "info"]) == EXIT_ERROR
    message = capsys.readouterr().err.strip()
    assert message.startswith(f"tether-ocp: error: TETHER_OCP_CACHE_MAX_MB = '{value}': must be")
    assert len(message.splitlines()) == 1


WRITER = textwrap.dedent("""
    import casadi as ca, numpy as np, sys
    from tether_ocp.integrators.compiled import cached, cached_library
    x = ca.SX.sym("x")
    for k in range(3):
        f = ca.Function(f"shared{k}", [x], [ca.sin(x) * (k + 1)])
        library, _ = cached_library(f"shared{k}", f"shared {k}", lambda f=f: [f])
        jitted, _ = cached(f"jitted{k}", f"jitted {k}",
                           lambda jit, k=k: ca.Function(f"jitted{k}", [x], [ca.cos(x) + k], jit))
        assert abs(float(library(0.5)) - np.sin(0.5) * (k + 1)) < 1e-15
        assert abs(float(jitted(0.5)) - (np.cos(0.5) + k)) < 1e-15
    print("ok")
""")


def test_concurrent_writers_and_evictions(compiling, monkeypatch):
    """Four processes build the same six Functions into one cache at once, under a cap that
    the cache's stale entries (used an hour ago) exceed eight times, so that each also evicts
    while the others write and load: every process gets every Function right, the stale go,
    and what is left is whole (loads again) with no temporary file behind."""
    monkeypatch.setenv("TETHER_OCP_CACHE_MAX_MB", "0.5")  # the six Functions take ~0.1 MB
    stale = [_file(cache.build_dir() / f"stale-{k}.casadi", 500_000, 3600.0) for k in range(8)]
    env = {**os.environ, "TETHER_OCP_COMPILE": "1"}
    writers = [subprocess.Popen([sys.executable, "-c", WRITER], env=env, text=True,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE)
               for _ in range(4)]
    results = [writer.communicate(timeout=300) for writer in writers]
    for writer, (out, err) in zip(writers, results):
        assert writer.returncode == 0 and out.strip() == "ok", err[-2000:]
    names = sorted(entry.path.name.split("-")[0] for entry in cache.entries())
    assert names == sorted([f"jitted{k}" for k in range(3)] + [f"shared{k}" for k in range(3)])
    assert not any(path.exists() for path in stale)
    assert not list(cache.build_dir().glob("*.tmp"))
    again = subprocess.run([sys.executable, "-c", WRITER], env=env, text=True,
                           capture_output=True, timeout=300)
    assert again.returncode == 0 and again.stdout.strip() == "ok", again.stderr[-2000:]
    assert len(cache.entries()) == 6  # loaded, not rebuilt: nothing added
