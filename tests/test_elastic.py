"""The elastic tether (tether_ocp.dynamics.elastic) against closed forms.

Free space (no force; the centre of mass at rest): a pair that separates from a slack start
snaps taut when l reaches L, at t = slack / v, and an undamped line peaks at v sqrt(k m_red)
and releases them at -v after half its period; with damping the taut phase is the linear
damped oscillator's (closed form below); a spinning pair bounces inside the circle l = L
through many slack and taut phases with its energy kept. In orbit: the line's longitudinal
mode has the frequency sqrt(k / m_red) (orbital corrections ~ n^2 / omega^2 ~ 1e-9), the
tension averaged over the mode's period tends to the rigid line's as 1 / k, and the
retrograde case goes slack where the rigid line does and carries on.

The runs are compiled (the `compiling` fixture): the line's mode, 3.6 Hz for 0.5 mm
Dyneema on 10 m, takes hundreds of thousands of steps an orbit; the stiff limit (EA 1e6
and 1e7 N over 3 orbits) is marked slow.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import tether_ocp
from tether_ocp.analysis.executors import LocalExecutor
from tether_ocp.analysis.sweep import run_sweep
from tether_ocp.dynamics.elastic import ElasticTether, snap_peak_ratio
from tether_ocp.dynamics.length import ConstantLength
from tether_ocp.events import propagate_through_events, scan_count
from tether_ocp.integrators.base import IntegratorSettings
from tether_ocp.integrators.integration import Stepper
from tether_ocp.tension import compiled_tension, tension_extreme

SCENARIOS = Path(__file__).parents[1] / "scenarios"
SNAP = SCENARIOS / "slack_snap_elastic.toml"
M1, M2, LENGTH, EA = 15.0, 5.0, 10.0, 2e4
M_RED = M1 * M2 / (M1 + M2)
K = EA / LENGTH
OMEGA = math.sqrt(K / M_RED)


@pytest.fixture(scope="module")
def compiled(shared_cache):
    """The compiled path with the session's shared cache (as ``compiling``, but the line's
    integrators are compiled once: notebook 04 loads them too)."""
    from tether_ocp.integrators import compiled as compiled_code

    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("TETHER_OCP_COMPILE", "1")
        patch.setenv("TETHER_OCP_CACHE", str(shared_cache))
        patch.delenv("TETHER_OCP_CC", raising=False)
        if compiled_code.compiler() is None:
            pytest.skip("no C compiler on this machine")
        yield


def _free_pair(damping: float = 0.0) -> ElasticTether:
    return ElasticTether(M1, M2, [], [], ConstantLength(LENGTH), stiffness_N=EA,
                         damping_ratio=damping)


def _state(stretch: float, stretch_rate: float, spin: float = 0.0) -> np.ndarray:
    """The centre of mass at rest far from the origin (nothing depends on it), the line along
    x, turning about z at ``spin`` (rad/s)."""
    return np.array([7e6, 0, 0, 0, 0, 0, 1, 0, 0, 0, spin, 0, stretch, stretch_rate,
                     float(stretch > 0)], dtype=float)


def _run(model, x0, duration_s: float, output_step_s: float):
    p = model.params.values()
    scaling = model.state_scales(x0, p)
    settings = IntegratorSettings("dop853", 1e-14)
    scan = Stepper(model, settings, scaling,
                   outputs=scan_count(model.regime_period_s(p), output_step_s))
    step = Stepper(model, settings, scaling)
    grid = output_step_s * np.arange(round(duration_s / output_step_s) + 1)
    run = propagate_through_events(model, compiled_tension(model)[0], scan, step, grid,
                                   x0, p)
    return p, step, grid, run


def test_an_undamped_snap(compiled):
    """1 cm slack, 10 cm/s apart: taut at 0.1 s exactly, peak v sqrt(k m_red) = 8.66 N,
    slack again half a period later, flying apart at -v."""
    slack, speed = 0.01, 0.1
    model = _free_pair()
    p, step, _, run = _run(model, _state(-slack, speed), 0.4, 0.05)
    kinds = [event.kind for event in run.events]
    retaut, release = (event.t_s for event in run.events)
    peak = tension_extreme(model, p, run.samples, step, largest=True)
    print(f"\nsnap: retaut {retaut!r} s, release {release!r} s, peak {peak.tension_N!r} N")
    assert kinds == ["retaut", "slack"]
    assert abs(retaut - slack / speed) <= 1e-9
    assert abs(release - (slack / speed + math.pi / OMEGA)) <= 1e-9
    assert abs(peak.tension_N / (speed * math.sqrt(K * M_RED)) - 1) <= 1e-9
    assert abs(run.events[1].state[13] / -speed - 1) <= 1e-9


def test_a_damped_snap_is_the_linear_oscillators(compiled):
    """zeta = 0.1: the line takes up the pull where g = k s + c s' = 0, i.e. c v / k before
    l = L, and then g = Q exp(-zeta omega tau) sin(omega_d tau) until it is 0 again at
    pi / omega_d, Q = g'(0) / omega_d; its peak at tan(omega_d tau) = omega_d / (zeta omega),
    the rebound speed x'(pi / omega_d) of x'' + 2 zeta omega x' + omega^2 x = 0 from
    x(0) = -c v / k, x'(0) = v."""
    zeta, slack, speed = 0.1, 0.01, 0.1
    model = _free_pair(zeta)
    p, step, _, run = _run(model, _state(-slack, speed), 0.4, 0.05)
    c = 2 * zeta * math.sqrt(K * M_RED)
    omega_d = OMEGA * math.sqrt(1 - zeta**2)
    x0 = -c * speed / K
    a, b = x0, (speed + zeta * OMEGA * x0) / omega_d

    def x_rate(tau):
        decay = math.exp(-zeta * OMEGA * tau)
        return decay * ((-zeta * OMEGA * a + omega_d * b) * math.cos(omega_d * tau)
                        + (-zeta * OMEGA * b - omega_d * a) * math.sin(omega_d * tau))

    q = (K * speed + c * (-2 * zeta * OMEGA * speed - OMEGA**2 * x0)) / omega_d
    tau_peak = math.atan2(omega_d, zeta * OMEGA) / omega_d
    peak_exact = q * math.exp(-zeta * OMEGA * tau_peak) * math.sin(omega_d * tau_peak)
    onset = (slack + x0) / speed
    retaut, release = (event.t_s for event in run.events)
    peak = tension_extreme(model, p, run.samples, step, largest=True)
    rebound = run.events[1].state[13]
    print(f"\ndamped snap: peak {peak.tension_N!r} N (closed form {peak_exact!r}), rebound "
          f"{rebound!r} m/s (closed form {x_rate(math.pi / omega_d)!r})")
    assert abs(retaut - onset) <= 1e-9
    assert abs(release - (onset + math.pi / omega_d)) <= 1e-9
    assert abs(peak.t_s - (onset + tau_peak)) <= 1e-6
    assert abs(peak.tension_N / peak_exact - 1) <= 1e-9
    assert abs(rebound / x_rate(math.pi / omega_d) - 1) <= 1e-9
    assert abs(snap_peak_ratio(zeta) * speed * math.sqrt(K * M_RED) / peak_exact - 1) <= 1e-14


def test_energy_through_a_hundred_slack_and_taut_cycles(compiled):
    """A pair 9 m apart, separating at 1 m/s and turning at 1/9 rad/s, flies straight (slack)
    across the circle l = L and bounces off it (taut) every ~11 s: over 100 cycles the
    undamped line keeps the energy to 1e-10."""
    model = _free_pair()
    x0 = _state(-1.0, 1.0, spin=1.0 / 9.0)
    p, _, grid, run = _run(model, x0, 1150.0, 1.0)
    snaps = sum(event.kind == "retaut" for event in run.events)
    times = np.concatenate([grid, [event.t_s for event in run.events]])
    states = np.vstack([run.states, [event.state for event in run.events]])
    energy = np.asarray(model.energy(times[None, :], states.T, p)).ravel()
    drift = np.max(np.abs(energy - energy[0])) / abs(energy[0])
    print(f"\n{snaps} snaps over {grid[-1]:.0f} s: energy drift {drift:.1e}")
    assert snaps >= 100
    assert drift <= 1e-10


def test_the_longitudinal_mode(compiled):
    """fig03 (at equilibrium) with an undamped 2e4 N line stretched 1e-8 m beyond its
    static stretch: the stretch oscillates at sqrt(k / m_red) (zero crossings over 100
    periods) to 1e-6; the orbital correction, ~3 n^2 / (2 omega^2) = 4e-9, is far below."""
    scenario = tether_ocp.load_scenario(SCENARIOS / "fig03_baseline_400km.toml")
    static = 3 * (1.1313668e-3) ** 2 * LENGTH * M_RED / K  # 3 n^2 L m_red / k
    elastic = scenario.updated({"tether": {"model": "elastic", "stiffness_N": EA,
                                           "initial_stretch_m": static + 1e-8},
                                "propagation": {"duration_s": 28.0, "output_step_s": 0.002,
                                                "integrator": "dop853"}})
    trajectory = tether_ocp.simulate(elastic)
    wave = trajectory.stretch_m - np.mean(trajectory.stretch_m)
    k = np.flatnonzero(np.sign(wave[:-1]) != np.sign(wave[1:]))
    crossings = trajectory.t_s[k] - wave[k] * np.diff(trajectory.t_s)[k] / (wave[k + 1] - wave[k])
    slope = np.polyfit(np.arange(crossings.size), crossings, 1)[0]  # half periods
    measured = math.pi / slope
    print(f"\nlongitudinal mode: {crossings.size} zero crossings, omega {measured!r} rad/s, "
          f"sqrt(k / m_red) = {OMEGA!r}: {measured / OMEGA - 1:.1e}")
    assert trajectory.events == []  # taut throughout
    assert crossings.size >= 200
    assert abs(measured / OMEGA - 1) <= 1e-6


@pytest.mark.slow  # 2 min: 3 orbits at 163 and 516 rad/s, ~40 million steps
def test_the_stiff_limit(compiled):
    """fig05 (the tumbling tether) over 3 orbits, taut throughout: the elastic tension
    averaged over the line's period at every 50th output against the rigid line's over the
    same window, relative to its peak: <= 1e-4 at EA = 1e6 N, and 10x smaller at 1e7."""
    scenario = tether_ocp.load_scenario(SCENARIOS / "fig05_beta20_alphadot.toml").updated(
        {"propagation": {"duration_orbits": 3.0, "integrator": "dop853"}})
    rigid = tether_ocp.Propagator(scenario)
    differences = {}
    for stiffness in (1e6, 1e7):
        elastic = tether_ocp.Propagator(scenario.updated(
            {"tether": {"model": "elastic", "stiffness_N": stiffness}}))
        run = elastic.run(elastic.x0)
        assert run.events == []
        period = elastic.model.regime_period_s(elastic.p)
        differences[stiffness] = _period_average_difference(rigid, elastic, run, period)
    print(f"\nstiff limit: {differences}")
    assert differences[1e6] <= 1e-4
    assert differences[1e7] <= differences[1e6] / 8


def _period_average_difference(rigid, elastic, run, period: float) -> float:
    """The largest |mean T_elastic - mean T_rigid| over one line period after every 50th
    output, over the rigid line's peak tension (both sampled 64 times a period)."""
    rigid.build()
    rigid_run = rigid.run(rigid.x0)
    window = {}
    for name, propagator, states in (("rigid", rigid, rigid_run.states),
                                     ("elastic", elastic, run.states)):
        model, p = propagator.model, propagator.p
        stepper = Stepper(model, propagator.settings,
                           model.state_scales(propagator.x0, p), outputs=64)
        means = []
        for k in range(0, len(propagator.grid) - 1, 50):
            t0 = float(propagator.grid[k])
            sub = stepper.outputs(states[k], p, t0, period)
            times = t0 + period * stepper.times
            means.append(float(np.mean(np.asarray(model.tension(times[None, :], sub.T, p)))))
        window[name] = np.array(means)
    return float(np.max(np.abs(window["elastic"] - window["rigid"]))
                 / np.max(np.abs(rigid_run.tension_N)))


@pytest.mark.parametrize("stiffness", [
    pytest.param(1e6, marks=pytest.mark.slow),  # 25 s: 1.3e6 samples of the 163 rad/s mode
    2e4])
def test_through_slack(compiled, stiffness):
    """slack_retrograde_alphadot with EA = 1e6 N (and the shipped 2e4 N) over 2000 s: the
    line goes slack within 1e-3 s of the rigid line's 618.283 s, snaps taut again (at
    1885 s), and the run carries on with its slack intervals and peaks reported."""
    scenario = tether_ocp.load_scenario(SCENARIOS / "slack_retrograde_alphadot.toml").updated(
        {"propagation": {"duration_s": 2000.0}})
    rigid = tether_ocp.simulate(scenario)
    elastic = tether_ocp.simulate(scenario.updated(
        {"tether": {"model": "elastic", "stiffness_N": stiffness, "damping_ratio": 0.05}}))
    summary = elastic.summary()
    print(f"\nthrough slack: rigid {rigid.slack_t_s!r} s, elastic {elastic.slack_t_s!r} s; "
          f"{summary['snap_count']} snaps, peak {summary['tension_peak_N']:.4g} N at "
          f"{summary['tension_peak_t_s']:.3f} s; intervals {summary['slack_intervals_s'][:3]}")
    assert rigid.status == "slack" and elastic.status == "completed"
    assert abs(elastic.slack_t_s - rigid.slack_t_s) <= 1e-3
    assert elastic.t_s[-1] == pytest.approx(2000.0)
    assert summary["snap_count"] >= 1 and summary["slack_intervals_s"][0][0] == elastic.slack_t_s
    assert summary["tension_peak_N"] > 1e3 * rigid.tension_N[0]  # the snap, not the orbit
    assert summary["tension_peak_t_s"] > summary["slack_intervals_s"][0][1]



def test_a_sweep_reports_each_samples_peak_and_time_slack(compiled):
    """Three samples of the retrograde swing over 2500 s: each one's peak tension and total
    slack time are those of its own run (the summary's peak, its slack intervals summed)."""
    scenario = tether_ocp.load_scenario(SNAP).updated({
        "propagation": {"duration_s": 2500.0},
        "uncertainty": {"samples": 3, "seed": 1, "alpha_dot_rad_s": {"dist": "normal",
                                                                        "sd": 2e-4}}})
    result = run_sweep(scenario, executor=LocalExecutor(1))
    summary = result.summary()
    assert summary["slack_samples"] == 3 and summary["slack_total_s"]["min"] > 0
    for k in range(3):
        rate = float(result.values["alpha_dot_rad_s"][k])
        own = tether_ocp.simulate(scenario.updated(
            {"libration": {"alpha_dot_rad_s": rate}})).summary()
        slack = sum((2500.0 if end is None else end) - start
                    for start, end in own["slack_intervals_s"])
        assert result.tension_peak_N[k] == own["tension_peak_N"]
        assert result.slack_total_s[k] == pytest.approx(slack, rel=1e-12)
        assert result.slack_t_s[k] == own["slack_t_s"]
        assert result.tension_min_N[k] == 0.0


@pytest.mark.parametrize("change, message", [
    ({"tether": {"stiffness_N": None}},
     'missing required key [tether] stiffness_N (the axial stiffness EA in N, > 0) with '
     '[tether] model = "elastic"'),
    ({"tether": {"damping_ratio": -0.1}}, "[tether] damping_ratio = -0.1: must be >= 0"),
    ({"tether": {"stiffness_N": 0.0}}, "[tether] stiffness_N = 0.0: must be > 0"),
    ({"tether": {"model": "rigid"}},
     '[tether] stiffness_N = 20000.0: applies to model = "elastic" only, not to model = '
     '"rigid"'),
    ({"propagation": {"state_correction": "paper"}},
     '[propagation] state_correction = "paper": applies to model = "rigid" (its length '
     'constraint); model = "elastic" has none: leave it out'),
])
def test_bad_elastic_input_is_one_line_naming_the_key_and_rule(change, message):
    with pytest.raises(tether_ocp.ScenarioError) as raised:
        _updated_without_none(tether_ocp.load_scenario(SNAP), change)
    text = str(raised.value)
    assert "\n" not in text and text.endswith(message), text


def _updated_without_none(scenario, change):
    """The scenario with ``change`` applied, a value None removing its key."""
    raw = {table: dict(values) if isinstance(values, dict) else values
           for table, values in scenario.raw.items()}
    for table, values in change.items():
        for key, value in values.items():
            if value is None:
                raw[table].pop(key)
            else:
                raw[table][key] = value
    return tether_ocp.scenario_from_dict(raw, scenario.source)


def test_sensitivity_is_refused_in_one_line():
    with pytest.raises(tether_ocp.ScenarioError, match="derivatives through the elastic "
                       "line's slack and retaut events are not provided"):
        tether_ocp.tension_sensitivity(tether_ocp.load_scenario(SNAP))


@pytest.mark.slow  # 12 s, most of it compiling CVODES's sensitivities of the line
def test_the_minimums_derivative_on_the_taut_line(compiled):
    """The derivatives the envelope steps on, for the elastic line (integrated in its taut
    regime): d T_min / d alpha_dot over 600 s of the baseline against central differences
    of two propagations, to 1e-5. The line is damped (zeta 0.1): undamped, the start at rest
    in its static stretch leaves a ripple of its mode, (dT/dt) / omega ~ 4e-9 N, whose
    minima between the outputs the minimum does not resolve."""
    from tether_ocp.analysis.sensitivity import SensitivityPropagator
    from tether_ocp.analysis.values import StudyValues

    scenario = tether_ocp.load_scenario(SCENARIOS / "fig03_baseline_400km.toml").updated(
        {"tether": {"model": "elastic", "stiffness_N": EA, "damping_ratio": 0.1},
         "propagation": {"duration_s": 600.0}})
    propagator = SensitivityPropagator(scenario, 1)
    values = StudyValues(scenario, propagator.model)
    rate, h = 1e-3, 1e-6
    x0, p, dx0, dp = values.linearised(["alpha_dot_rad_s"], [rate])
    derivative = float(propagator(x0, p, dx0, dp).minimum_derivatives[0])
    ends = [propagator(*values.linearised(["alpha_dot_rad_s"], [rate + sign * h])).minimum
            for sign in (1, -1)]
    difference = (ends[0].tension_N - ends[1].tension_N) / (2 * h)
    print(f"\ndT_min/dalpha_dot {derivative!r}, central difference {difference!r}")
    assert abs(derivative / difference - 1) <= 1e-5


@pytest.mark.slow  # 20 s for the elastic line's 7 propagations with derivatives
def test_the_envelope_of_the_elastic_line_is_the_rigid_ones(compiled):
    """The margin applies to the minimum tension, whatever the line: the baseline's rate
    limit along +alpha_dot for a 20 uN margin over 3300 s, EA 2e4 N against rigid, to the
    envelope's own tolerance (1e-7 relative, twice for the two)."""
    from tether_ocp.analysis.envelope import RATE_RTOL, safe_envelope

    baseline = tether_ocp.load_scenario(SCENARIOS / "fig03_baseline_400km.toml").updated(
        {"propagation": {"duration_s": 3300.0}})
    limits = [safe_envelope(scenario, "rates", margin_N=2e-5, directions=1).magnitude[0]
              for scenario in (baseline, baseline.updated(
                  {"tether": {"model": "elastic", "stiffness_N": EA}}))]
    print(f"\nrate limits: rigid {limits[0]!r}, elastic {limits[1]!r} rad/s")
    assert abs(limits[1] / limits[0] - 1) <= 2 * RATE_RTOL
