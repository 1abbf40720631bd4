"""The compiled hot path: built once, cached on disk, same numbers as the virtual machine."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import tether_ocp
from tether_ocp.integrators import compiled

SCENARIO = tether_ocp.load_scenario(
    Path(__file__).parents[1] / "scenarios" / "fig05_beta20_alphadot.toml"
).updated({"propagation": {"duration_s": 3000.0, "integrator": "idas"}})


def test_second_run_loads_the_compiled_model_from_the_cache(compiling):
    first = tether_ocp.simulate(SCENARIO)
    second = tether_ocp.simulate(SCENARIO)
    files = list(compiling.glob("build-*/tether_idas-*.so"))
    print(f"cold build {first.build_s:.2f} s, warm {second.build_s:.2f} s")
    assert first.summary()["cache_hit"] is False and second.summary()["cache_hit"] is True
    assert len(files) == 1  # the grid integrator and the stepper are made around one oracle
    assert second.build_s < first.build_s
    np.testing.assert_array_equal(first.tension_N, second.tension_N)


def test_a_process_loads_each_compiled_model_once(compiling):
    first = tether_ocp.simulate(SCENARIO)
    for file in compiling.glob("build-*/tether_idas-*.so"):
        file.unlink()
    again = tether_ocp.simulate(SCENARIO)  # served from memory: nothing read, nothing rebuilt
    assert again.summary()["cache_hit"] is True
    assert not list(compiling.glob("build-*/tether_idas-*.so"))
    np.testing.assert_array_equal(first.tension_N, again.tension_N)


@pytest.fixture
def counted(compiling, tmp_path_factory, monkeypatch):
    """The compiler as a script that logs each invocation (CasADi's jit and ours alike) and
    runs gcc or cc; returns the log's path."""
    import shutil

    real = compiled.compiler()
    bin_dir = tmp_path_factory.mktemp("bin")
    log = bin_dir / "invocations.log"
    script = bin_dir / "counted-cc"
    script.write_text(f'#!/bin/sh\necho "$@" >> "{log}"\nexec "{shutil.which(real)}" "$@"\n')
    script.chmod(0o755)
    monkeypatch.setenv("TETHER_OCP_CC", str(script))
    log.write_text("")
    return log


@pytest.mark.parametrize("case", ["idas fig07", "dop853 fig07", "taylor fig05"])
def test_a_new_grid_duration_or_tolerance_compiles_nothing(counted, case):
    """The issue's criterion: a scenario whose model is cached runs with another output step,
    duration and rtol without a compiler invocation, its build under 1 s. fig07 holds the
    ephemeris and the Earth orientation, whose data depend on the span; taylor keeps its
    order (rtol 1e-14 and 3e-15 are both order 18)."""
    integrator, figure = case.split()
    path = Path(__file__).parents[1] / "scenarios" / (
        "fig07_perturbed_baseline.toml" if figure == "fig07" else "fig05_beta20_alphadot.toml")
    rtols = (1e-14, 3e-15) if integrator == "taylor" else (3e-13, 1e-11)
    base = tether_ocp.load_scenario(path).updated({"propagation": {
        "integrator": integrator, "duration_s": 1800.0, "output_step_s": 10.0,
        "rtol": rtols[0]}})
    first = tether_ocp.simulate(base)
    assert first.summary()["cache_hit"] is False and counted.read_text()
    counted.write_text("")
    for change in ({"output_step_s": 7.0}, {"duration_s": 3000.0}, {"rtol": rtols[1]},
                   {"output_step_s": 30.0, "duration_s": 600.0, "rtol": rtols[1]}):
        run = tether_ocp.simulate(base.updated({"propagation": change}))
        print(f"{case} {change}: build {run.build_s:.3f} s, cache hit {run.summary()['cache_hit']}")
        assert run.summary()["cache_hit"] is True
        assert run.build_s < 1.0
        assert counted.read_text() == "", f"{change} invoked the compiler"


def test_compiled_and_interpreted_give_the_same_trajectory(compiling, monkeypatch):
    fast = tether_ocp.simulate(SCENARIO)
    monkeypatch.setenv("TETHER_OCP_COMPILE", "0")
    slow = tether_ocp.simulate(SCENARIO)
    assert slow.summary()["cache_hit"] is None
    peak = np.max(np.abs(slow.tension_N))
    assert np.max(np.abs(fast.tension_N - slow.tension_N)) < 1e-10 * peak


def test_a_changed_model_is_a_new_cache_entry(compiling):
    tether_ocp.simulate(SCENARIO)
    other = tether_ocp.simulate(SCENARIO.updated({"satellites": {"m2_kg": 6.0}}))
    # masses are parameters, not constants: the same compiled model serves
    assert other.summary()["cache_hit"] is True
    tether_ocp.simulate(SCENARIO.updated({"propagation": {"rtol": 1e-11}}))
    assert len(list(compiling.glob("build-*/tether_idas-*.so"))) == 1  # rtol is data of the oracle
    changed = tether_ocp.simulate(SCENARIO.updated({"propagation": {"layout": "satellites"}}))
    assert changed.summary()["cache_hit"] is False
    assert len(list(compiling.glob("build-*/tether_idas-*.so"))) == 2


def test_without_a_compiler_the_virtual_machine_runs_with_one_warning(compiling, monkeypatch):
    monkeypatch.setenv("TETHER_OCP_CC", "no-such-compiler-here")
    monkeypatch.setattr(compiled, "_warned", False)
    with pytest.warns(RuntimeWarning, match="no C compiler found"):
        trajectory = tether_ocp.simulate(SCENARIO)
    assert trajectory.summary()["cache_hit"] is None
    assert not list(compiling.glob("build-*/*.casadi")) + list(compiling.glob("build-*/*.so"))


def test_state_correction_is_compiled_and_cached_too(compiling):
    scenario = SCENARIO.updated({"propagation": {"state_correction": "mass",
                                                 "output_step_s": 300.0}})
    first, second = tether_ocp.simulate(scenario), tether_ocp.simulate(scenario)
    assert len(list(compiling.glob("build-*/state_correction-*.casadi"))) == 1
    assert first.summary()["cache_hit"] is False and second.summary()["cache_hit"] is True
    assert second.summary()["length_error_max_m"] < 1e-13
    # another initial state: its scales are parameters of the correction, not constants
    other = tether_ocp.simulate(scenario.updated({"libration": {"alpha_deg": 15.0}}))
    assert other.summary()["cache_hit"] is True
    assert len(list(compiling.glob("build-*/state_correction-*.casadi"))) == 1


def test_dop853_is_compiled_once_for_every_tolerance(compiling):
    """rtol and the output grid are inputs of the compiled DOP853 loop, not constants."""
    loose = tether_ocp.simulate(SCENARIO.updated({"propagation": {"integrator": "dop853",
                                                                   "rtol": 1e-9}}))
    tight = tether_ocp.simulate(SCENARIO.updated({"propagation": {"integrator": "dop853",
                                                                   "rtol": 1e-13}}))
    assert loose.summary()["cache_hit"] is False and tight.summary()["cache_hit"] is True
    assert len(list(compiling.glob("build-*/tether_dop853_event-*.so"))) == 1
    assert tight.steps > loose.steps


def test_no_compiler_files_left_in_the_working_directory(compiling, tmp_path_factory,
                                                         monkeypatch):
    """A loaded compiled Function keeps a jit_tmp*.c file in the working directory while it
    lives: that must be the cache's scratch directory, not the user's."""
    from tether_ocp.dynamics.base import Scaling
    from tether_ocp.integrators.base import IntegratorSettings
    from tether_ocp.integrators.integration import GridIntegrator

    from tether_ocp.tension import tension_series

    work = tmp_path_factory.mktemp("work")
    monkeypatch.chdir(work)
    model, p, x0 = tether_ocp.prepare(SCENARIO)
    scaling = Scaling.at_initial_state(model, x0, p)
    built = GridIntegrator(model, IntegratorSettings(), [0.0, 10.0], scaling)
    loaded = GridIntegrator(model, IntegratorSettings(), [0.0, 10.0], scaling)
    assert not built.build_info.cache_hit and loaded.build_info.cache_hit
    tension_series(model, np.zeros(1), x0[None, :], p)  # a Function saved with its binary
    assert list(work.iterdir()) == []
    assert any((compiling / "scratch").glob("jit_tmp*"))  # where they are instead
    assert list(compiling.glob("build-*/tether_idas-*.so"))  # the oracle's library, in the cache


def test_the_integrated_residual_costs_what_the_model_costs():
    """IDAS compiles the residual and its Jacobian: scaling the variables must add only the
    scaling, not copy the accelerations that the ODE and the constraint share (copies
    doubled both, and the fig07 build time, before they were substituted together)."""
    import casadi as ca

    from tether_ocp.integrators.oracle import _dae, _newton_jacobian

    scenario = tether_ocp.load_scenario(
        Path(__file__).parents[1] / "scenarios" / "fig07_perturbed_baseline.toml")
    model, p, x0 = tether_ocp.simulation.prepare(scenario)
    dae = _dae(model, "idas", "tether_idas", central=False)
    residual = dae.n_instructions()  # what the oracle's library compiles
    unscaled = ca.Function("dae", [model.t, model.x, model.z, model.params.symbol],
                           [model.xdot, model.alg]).n_instructions()
    newton = _newton_jacobian(dae, _dae(model, "idas", "central", central=True))
    print(f"fig07 residual: {residual} instructions, the model's own {unscaled}; the Newton "
          f"matrix {newton.n_instructions()}")
    assert residual <= unscaled + 100  # 12 scalings in, 12 out, the constraint's scale
    assert newton.n_instructions() < residual / 5  # the central twin's: no geopotential


def test_compiled_sensitivities_are_the_interpreted_ones(compiling, monkeypatch):
    """Forward sensitivities run around the variational system (the state and its sensitivity
    equations, the central-gravity twin's block Newton matrix beside it, one library): on
    fig07, where the twin is not the model, the same derivatives as the virtual machine's
    SX Functions."""
    from tether_ocp.dynamics.base import Scaling
    from tether_ocp.integrators.base import IntegratorSettings
    from tether_ocp.integrators.integration import GridIntegrator

    scenario = tether_ocp.load_scenario(
        Path(__file__).parents[1] / "scenarios" / "fig07_perturbed_baseline.toml").updated(
        {"propagation": {"duration_s": 600.0}})

    def derivatives():
        model, p, x0 = tether_ocp.prepare(scenario)
        dx0 = np.zeros((12, 2))
        dx0[9, 0], dx0[6, 1] = 1e-3, 1e-3  # along the tether rate and the tether
        dp = np.zeros((p.size, 2))
        grid = np.linspace(0.0, 600.0, 7)
        integrator = GridIntegrator(model, IntegratorSettings("idas", 1e-11), grid,
                                    Scaling.at_initial_state(model, x0, p), directions=2)
        return integrator.sensitivities(x0, p, dx0, dp)[1], integrator.build_info

    fast, info = derivatives()
    assert info.compiled and list(compiling.glob("build-*/tether_idas_variational2-*.so"))
    monkeypatch.setenv("TETHER_OCP_COMPILE", "0")
    slow, _ = derivatives()
    scale = np.max(np.abs(slow), axis=(0, 1))
    error = np.max(np.abs(fast - slow), axis=(0, 1)) / scale
    print(f"compiled against interpreted sensitivities: {error}")
    assert np.all(error < 1e-8)
