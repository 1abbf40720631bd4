"""Compiled C for the hot path, cached on disk.

CasADi generates C for a Function (a one-step integrator's loop, the tension, the state
correction), the system compiler builds it (``jit`` with the ``shell`` compiler), and the
compiled Function is saved with the binary embedded (``jit_serialize = "embed"``) under a
key that hashes the symbolic model, the options and the CasADi version (:func:`cached`);
or a set of Functions becomes a shared library loaded with ``casadi.external``
(:func:`cached_library`: the oracle SUNDIALS integrators are made around). The next run
with the same model loads that file instead of compiling. Where the files live, and how
the cache is kept to its size, is :mod:`tether_ocp.integrators.cache`'s.

Environment:
    TETHER_OCP_COMPILE  "0" runs CasADi's virtual machine instead (no compiler needed);
    TETHER_OCP_CC       the C compiler (default gcc, else cc).
When no compiler is found the virtual machine is used, with one warning.
"""

from __future__ import annotations

import hashlib
import logging
import os
import platform
import shutil
import subprocess
import tempfile
import threading
import time
import warnings
import weakref
from collections import OrderedDict
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import casadi as ca

from tether_ocp.integrators.cache import build_dir, cache_dir, claim, stored

COMPILER_FLAGS = ("-O2",)
"""What every C compiler takes (the fallback of a compiler that refuses the others)."""
PORTABLE_FLAGS = ("-O2", "-fno-semantic-interposition")
"""The default: CasADi's generated helpers (casadi_sq, casadi_fmax, ...) are not static, so
in a shared library each call went through the PLT, not inlined; this lets gcc inline
them (same arithmetic without fused multiply-adds)."""
HOST_FLAGS = ("-O3", "-march=native", "-fno-semantic-interposition")
"""For loops dominated by arithmetic (the Taylor integrator's): the host's instruction set,
whose fused multiply-adds make the Taylor step 25 % cheaper (fig05, order 18, measured),
and -O3 (fig05 order 16, 12 h: 4 % less than -O2, min of 300 interleaved runs; the build
5.5 s instead of 4.8 s); the cache key then names the processor, since the code runs only
on its kind. Fused multiply-adds change roundings: check the accuracy of what is compiled
so."""

DERIVATIVE_FLAGS = ("-O1", "-march=native", "-fno-semantic-interposition")
"""For the large derivative Functions of the sensitivities (the oracle's forward derivatives,
the tension's gradient): fig07's cold build 37 -> 19 s against -O3 (-O2 takes as long),
the four sensitivities as fast (0.30-0.31 s both, interleaved runs)."""

_LOG = logging.getLogger("tether_ocp.build")
_LOCK = threading.Lock()  # jit writes its sources into the working directory
_warned = False
_LOADED: OrderedDict[Path, ca.Function] = OrderedDict()
_PER_MODEL: "weakref.WeakKeyDictionary[object, dict]" = weakref.WeakKeyDictionary()  # in this process, by cache file
_LOADED_MAX = 16


@dataclass(frozen=True)
class BuildInfo:
    """How a Function came to be: compiled now, loaded from the cache, or interpreted."""

    compiled: bool
    cache_hit: bool | None
    build_s: float

    def reused(self) -> "BuildInfo":
        """The same Function taken again in this process: a cache hit that took no time."""
        return BuildInfo(self.compiled, True if self.compiled else None, 0.0)


def all_cached(builds: Sequence[BuildInfo]) -> bool | None:
    """True if every compiled Function came from the cache; None if nothing was compiled."""
    compiled = [b for b in builds if b.compiled]
    return all(b.cache_hit for b in compiled) if compiled else None


def per_model(model, key: tuple, make: Callable[[], tuple]) -> tuple:
    """``make()``'s result (whose last element is its BuildInfo) for this model object and
    ``key``, made once per process; again, with the BuildInfo :meth:`~BuildInfo.reused`.
    The compiler and the cache directory belong to the key (a switch to either makes it
    anew)."""
    made = _PER_MODEL.setdefault(model, {})
    memo = (*key, compiler(), cache_dir())
    if memo in made:
        *result, info = made[memo]
        return (*result, info.reused())
    made[memo] = result = make()
    return result


def compiler() -> str | None:
    """The C compiler command, or None (then the virtual machine is used)."""
    if os.environ.get("TETHER_OCP_COMPILE", "1") == "0":
        return None
    preferred = os.environ.get("TETHER_OCP_CC")
    for name in ([preferred] if preferred else ["gcc", "cc"]):
        if shutil.which(name):
            return name
    global _warned
    if not _warned:
        warnings.warn("tether_ocp: no C compiler found (gcc, cc, or $TETHER_OCP_CC); running "
                      "CasADi's virtual machine, which is slower", RuntimeWarning, stacklevel=3)
        _warned = True
    return None


def cached(name: str, key_material: str, build: Callable[[dict], ca.Function],
           flags: tuple[str, ...] = PORTABLE_FLAGS) -> tuple[ca.Function, BuildInfo]:
    """A compiled Function from the cache, or built with ``build(jit_options)`` and stored.

    ``key_material`` must determine the Function completely (e.g. the serialized
    symbolic model and the options); ``build`` receives the CasADi options that
    switch on compilation (an empty dict when running the virtual machine); ``flags``
    are the compiler's (a compiler that refuses them builds with ``COMPILER_FLAGS``).
    """
    start = time.perf_counter()
    cc, path = _entry(name, key_material, flags, ".casadi")
    if cc is None:  # the virtual machine: kept in the process only (a Taylor loop takes 0.3 s)
        if path not in _LOADED:
            _keep(path, build({}))
        _LOADED.move_to_end(path)
        return _LOADED[path], BuildInfo(False, None, time.perf_counter() - start)
    if path in _LOADED:  # the key determines the Function: reuse it (even if the file is gone)
        _LOADED.move_to_end(path)
        return _LOADED[path], BuildInfo(True, True, time.perf_counter() - start)
    if claim(path):
        try:
            return _load(path), BuildInfo(True, True, time.perf_counter() - start)
        except RuntimeError:  # a truncated or foreign file, or evicted meanwhile: rebuild it
            path.unlink(missing_ok=True)
    with stored(path) as partial, tempfile.TemporaryDirectory(
            prefix="tether_ocp_jit_") as scratch, _inside(scratch), _announced(name, cc):
        try:
            function = build(_jit_options(cc, flags))
        except RuntimeError:
            if flags == COMPILER_FLAGS:
                raise
            function = build(_jit_options(cc, COMPILER_FLAGS))
        function.save(str(partial))  # embeds the compiled library
        del function  # CasADi removes its scratch files while they still exist
    return _load(path), BuildInfo(True, False, time.perf_counter() - start)


def cached_library(name: str, key_material: str, build: Callable[[], Sequence[ca.Function]],
                   flags: tuple[str, ...] = PORTABLE_FLAGS
                   ) -> tuple[ca.Function | None, BuildInfo]:
    """``casadi.external(name)`` of a shared library of ``build()``'s Functions, compiled
    once and kept in the cache like :func:`cached`; (None, info) without a compiler (the
    caller then runs the Functions themselves in the virtual machine).

    The first Function is named ``name``; the others are what CasADi looks for beside an
    external by name: ``jac_<name>`` (its Jacobian), ``fwd1_<name>`` (its forward
    derivative), ...
    A library is what a Function saved by :func:`cached` embeds, without the Function that
    calls it: an IDAS integrator made around it for another grid or tolerance compiles
    nothing.
    """
    start = time.perf_counter()
    path, info = compiled_library(name, key_material, build, flags)
    if path is None:
        return None, info
    if path in _LOADED:
        _LOADED.move_to_end(path)
        return _LOADED[path], info
    external = ca.external(name, str(path))
    _keep(path, external)
    return external, BuildInfo(True, info.cache_hit, time.perf_counter() - start)


def compiled_library(name: str, key_material: str, build: Callable[[], Sequence[ca.Function]],
                     flags: tuple[str, ...] = PORTABLE_FLAGS, extra_source: str = ""
                     ) -> tuple[Path | None, BuildInfo]:
    """The cache path of a shared library of ``build()``'s Functions' C followed by
    ``extra_source`` (C calling them), compiled once; (None, info) without a compiler.
    ``key_material`` must determine the Functions, ``extra_source`` is part of the key."""
    start = time.perf_counter()
    key = f"{key_material}\n{extra_source}" if extra_source else key_material
    cc, path = _entry(name, key, flags, ".so")
    if cc is None:
        return None, BuildInfo(False, None, time.perf_counter() - start)
    hit = path in _LOADED or claim(path)
    if not hit:
        with stored(path) as partial, tempfile.TemporaryDirectory(
                prefix="tether_ocp_cc_") as scratch, _announced(name, cc):
            generator = ca.CodeGenerator(f"{name}.c")
            for function in build():
                generator.add(function)
            source = Path(generator.generate(scratch + os.sep))
            if extra_source:
                source.write_text(source.read_text() + extra_source)
            for attempt in (flags, COMPILER_FLAGS):
                done = subprocess.run([cc, *attempt, "-fPIC", "-shared", str(source), "-o",
                                       str(partial), "-lm"], capture_output=True, text=True)
                if done.returncode == 0 or attempt == COMPILER_FLAGS:
                    break
            if done.returncode != 0:
                raise RuntimeError(f"{cc} failed on {name}: {done.stderr.strip()[-2000:]}")
    return path, BuildInfo(True, hit, time.perf_counter() - start)


@contextmanager
def _announced(name: str, cc: str) -> Iterator[None]:
    """Say on the ``tether_ocp`` logger (the command line prints it) that ``name`` is being
    compiled, and how long it took: a first run's compilations take seconds each."""
    _LOG.info("compiling %s with %s (cached for the next runs) ...", name, cc)
    start = time.perf_counter()
    yield
    _LOG.info("compiled %s in %.1f s", name, time.perf_counter() - start)


def _entry(name: str, key_material: str, flags: tuple[str, ...], suffix: str
           ) -> tuple[str | None, Path]:
    """The compiler (None: the virtual machine) and the cache file of a Function whose
    ``key_material`` determines it, compiled with ``flags``."""
    cc = compiler()
    host = _host_processor() if cc is not None and "-march=native" in flags else ""
    digest = hashlib.sha256("\n".join(
        [key_material, ca.__version__, cc or "virtual machine", *flags, host]
    ).encode()).hexdigest()[:20]
    return cc, build_dir() / f"{name}-{digest}{suffix}"


def _jit_options(cc: str, flags: tuple[str, ...]) -> dict:
    """CasADi's options that compile a Function with ``cc flags`` and embed the binary."""
    return {"jit": True, "compiler": "shell", "jit_serialize": "embed",
            "jit_options": {"compiler": cc, "flags": list(flags), "verbose": False}}


@lru_cache(maxsize=1)
def _host_processor() -> str:
    """The processor that ``-march=native`` compiles for: its model and features."""
    try:
        lines = Path("/proc/cpuinfo").read_text().splitlines()
    except OSError:
        return f"{platform.machine()} {platform.processor()}"
    return "\n".join(sorted({line for line in lines
                              if line.startswith(("model name", "flags", "Features", "CPU part"))}))


def _load(path: Path) -> ca.Function:
    """Function.load from the cache's scratch directory (a loaded Function keeps a
    ``jit_tmp*.c`` file in the working directory while it lives, which belongs there
    and not in the user's directory), kept for the next call in this process: a load
    costs 0.07 s for the fig07 IDAS integrator, as much as its 12 h run."""
    scratch = cache_dir() / "scratch"
    scratch.mkdir(parents=True, exist_ok=True)
    with _inside(scratch):
        function = ca.Function.load(str(path))
    _keep(path, function)
    return function


def _keep(path: Path, function: ca.Function) -> None:
    """Remember ``function`` under its cache path, the last ``_LOADED_MAX`` of them."""
    _LOADED[path] = function
    if len(_LOADED) > _LOADED_MAX:
        _LOADED.popitem(last=False)


@contextmanager
def _inside(directory) -> Iterator[None]:
    """Run in ``directory`` (CasADi writes its compiler files into the working directory),
    one thread at a time, and come back."""
    with _LOCK:
        here = os.getcwd()
        os.chdir(directory)
        try:
            yield
        finally:
            os.chdir(here)
