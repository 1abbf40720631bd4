"""A scenario's symbolic model kept with the compiled code: a warm run loads it.

Building fig07's model (the forces' expressions, the environment's series, the tether's
constraint differentiated twice) takes 0.125 s, a quarter of a warm command-line run; its
:attr:`~tether_ocp.dynamics.rigid.RigidTether.core` is saved in the cache directory and a warm
``build_model`` (the forces' data, the core loaded, the model derived from it) takes 0.04 s.

The key is what the model's expressions depend on and nothing more: the scenario without
the values that are only parameter values or the initial state (the keys the scenario's
schema marks as data, :func:`tether_ocp.scenario.schema.data_keys`;
``tests/test_model_cache.py`` checks that changing each of them changes no expression),
the names of the parameters (they hold the environment's slots and a knot profile's knots),
the package build (:func:`~tether_ocp.integrators.cache.package_build`: the gravity fields
and tables a scenario can name are among its files, and their coefficients are constants of
the expressions) and CasADi's version. Without a compiler (``TETHER_OCP_COMPILE=0``) the
cores are kept in the process only, like the interpreted Functions.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable, Sequence

import casadi as ca

from tether_ocp.integrators.cache import build_dir, claim, package_build, stored
from tether_ocp.integrators.compiled import compiler
from tether_ocp.scenario.schema import data_keys
from tether_ocp.dynamics.rigid import RigidTether

_CORES: dict[str, ca.Function] = {}  # in this process, by key


def structure_key(raw: dict, parameter_names: Sequence[str]) -> str:
    """The key of the model a scenario (its TOML table ``raw``) builds with these parameters."""
    data, whole = data_keys()
    structure = {table: ({key: value for key, value in entries.items()
                          if key not in data.get(table, ())}
                         if isinstance(entries, dict) else entries)
                 for table, entries in raw.items() if table not in whole}
    text = json.dumps([structure, list(parameter_names), package_build(), ca.__version__],
                      sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def cached_model(key: str, make: Callable[[ca.Function | None], RigidTether]) -> RigidTether:
    """The model ``make(core)`` derives from the core under ``key`` (from this process or
    the cache directory); without one, ``make(None)`` builds it and its core is kept."""
    core = _CORES.get(key)
    path = build_dir() / f"model-{key}.casadi"
    keep = compiler() is not None
    if core is None and keep and claim(path):
        try:
            core = ca.Function.load(str(path))
        except RuntimeError:  # a truncated or foreign file: build it again
            path.unlink(missing_ok=True)
    if core is not None:
        _CORES[key] = core
        model = make(core)
        model.structure_key = key
        return model
    model = make(None)
    model.structure_key = key
    if keep:
        with stored(path) as partial:
            model.core.save(str(partial))
    _CORES[key] = model.core
    return model
