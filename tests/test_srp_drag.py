"""Solar radiation pressure, atmospheric density and drag.

Independent evaluations used (DESIGN.md "Checks every change can use"):

* the exact conical shadow fraction, written here in numpy from the disk-overlap
  geometry (Montenbruck & Gill, *Satellite Orbits*, 2000, Sect. 3.4), against the
  smooth shadow factor;
* closed-form accelerations (numpy) for SRP and drag at chosen points;
* the published density tables: Vallado, *Fundamentals of Astrodynamics and
  Applications*, 4th ed., Table 8-4 (rows typed in here again), and Montenbruck &
  Gill Table 3.8 nodes and their exponential interpolation formula (Sect. 3.5.2);
* the WGS 84 shadow edge against the tangency of the ray to the Sun found by
  minimising the ellipsoid's quadratic form along it (scipy);
* central finite differences against casadi's derivatives of both forces.

Run with ``pytest -s`` to see the measured magnitudes.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from tether_ocp.constants import GM_EARTH_M3_S2, R_EARTH_M
from tether_ocp.environment.atmosphere import (
    HARRIS_PRIESTER_TABLE_3_8,
    VALLADO_TABLE_8_4,
    ExponentialAtmosphere,
    HarrisPriesterAtmosphere,
    atmosphere_model,
)
from tether_ocp.environment.earth_orientation import EARTH_ROTATION_RATE_RAD_S as OMEGA_EARTH
from tether_ocp.environment.ellipsoid import WGS84, Ellipsoid
from tether_ocp.forces.drag import DEFAULT_AREA_M2, DEFAULT_CD, Drag, relative_velocity
from tether_ocp.forces.srp import (
    ASTRONOMICAL_UNIT_M,
    DEFAULT_CR,
    SOLAR_PRESSURE_N_M2,
    SUN_RADIUS_M,
    SolarRadiationPressure,
    shadow_factor,
)
from tether_ocp.parameters import Parameter, ParameterSet

AU = 149597870700.0
R400 = R_EARTH_M + 400e3
MASSES = (Parameter("m1_kg", 15.0, "kg"), Parameter("m2_kg", 5.0, "kg"))


def fixed_sun(t):
    """The Sun on the inertial x axis at 1 AU."""
    return ca.vertcat(AU, 0.0, 0.0)


def moving_sun(t):
    """A Sun circling the ecliptic (23.44 deg) once a year at 1 AU."""
    angle = 2 * math.pi * t / (365.25 * 86400.0)
    eps = math.radians(23.44)
    return AU * ca.vertcat(ca.cos(angle), ca.sin(angle) * math.cos(eps),
                           ca.sin(angle) * math.sin(eps))


def compiled(force):
    """Function (r, v, t, p) -> (a, da/dr, da/dv, da/dp) of a force on a 15/5 kg pair."""
    params = ParameterSet([*MASSES, *force.parameters])
    r, v, t = ca.SX.sym("r", 3), ca.SX.sym("v", 3), ca.SX.sym("t")
    a = force.acceleration(r, v, t, params.symbols)
    jac = [ca.jacobian(a, x) for x in (r, v, params.symbol)]
    fun = ca.Function("a", [r, v, t, params.symbol], [a, *jac])
    return fun, params.values()


def acceleration(force, r, v=(0.0, 0.0, 0.0), t=0.0):
    fun, p = compiled(force)
    return np.array(fun(r, v, t, p)[0]).ravel()


def central_differences(f, x, step):
    x = np.asarray(x, float)
    columns = []
    for i in range(x.size):
        dx = np.zeros_like(x)
        dx[i] = step
        columns.append((f(x + dx) - f(x - dx)) / (2 * step))
    return np.column_stack(columns)


# --------------------------------------------------------------------------- SRP
def exact_conical_fraction(r, s):
    """Unsmoothed visible fraction of the Sun (numpy, columns of r), with a, b, c."""
    radius = np.linalg.norm(r, axis=0)
    to_sun = s[:, None] - r
    distance = np.linalg.norm(to_sun, axis=0)
    a = np.arcsin(SUN_RADIUS_M / distance)
    b = np.arcsin(WGS84.equatorial_radius_m / radius)  # the equator: r and s in its plane
    c = np.arccos(np.clip(np.sum(-r * to_sun, axis=0) / (radius * distance), -1.0, 1.0))
    fraction = np.ones_like(c)
    fraction[c <= b - a] = 0.0
    part = (c > b - a) & (c < a + b)
    cp, ap, bp = c[part], a[part], b[part]
    x = (cp**2 + ap**2 - bp**2) / (2 * cp)
    y = np.sqrt(ap**2 - x**2)
    overlap = ap**2 * np.arccos(x / ap) + bp**2 * np.arccos((cp - x) / bp) - cp * y
    fraction[part] = 1.0 - overlap / (np.pi * ap**2)
    return fraction, a, b, c


def in_plane_orbit(angles_rad, radius=R400):
    """Positions on a circle in the x-y plane; the Sun (fixed_sun) is in that plane."""
    return radius * np.vstack([np.cos(angles_rad), np.sin(angles_rad), 0 * angles_rad])


@pytest.fixture(scope="module")
def shadow_sweep():
    """Smooth and exact shadow factors through shadow entry at 400 km (20001 points)."""
    angles = np.radians(np.linspace(100.0, 120.0, 20001))
    r = in_plane_orbit(angles)
    sun = np.array([AU, 0.0, 0.0])
    rs, ss = ca.SX.sym("r", 3), ca.SX.sym("s", 3)
    smooth = ca.Function("nu", [rs, ss], [shadow_factor(rs, ss)]).map(angles.size)
    nu = np.array(smooth(r, np.tile(sun[:, None], (1, angles.size)))).ravel()
    exact, a, b, c = exact_conical_fraction(r, sun)
    return angles, r, nu, exact, a, b, c


def test_srp_magnitude_and_direction_in_sunlight():
    srp = SolarRadiationPressure(1, area_m2=0.25, cr=1.3, sun_position=fixed_sun)
    r = np.array([R400, 0.0, 0.0])  # sub-solar side, full Sun
    a = acceleration(srp, r)
    distance = AU - R400
    expected = SOLAR_PRESSURE_N_M2 * (AU / distance) ** 2 * 1.3 * 0.25 / 15.0
    print(f"\nSRP, A/m = 0.25/15 m^2/kg, Cr = 1.3, sunlit: |a| = {np.linalg.norm(a):.4e} m/s^2")
    np.testing.assert_allclose(a, [-expected, 0.0, 0.0], rtol=1e-12, atol=1e-22)
    assert 5e-8 < np.linalg.norm(a) < 2e-7
    # away from the Sun, and scaling with 1/distance^2: at 0.98 AU the same pair
    near = SolarRadiationPressure(1, area_m2=0.25,
                                  sun_position=lambda t: ca.vertcat(0.98 * AU, 0, 0))
    ratio = np.linalg.norm(acceleration(near, r)) / np.linalg.norm(a)
    assert ratio == pytest.approx((distance / (0.98 * AU - R400)) ** 2, rel=1e-12)


def test_shadow_factor_sunlight_and_umbra():
    sun = ca.DM([AU, 0.0, 0.0])
    assert float(shadow_factor(ca.DM([R400, 0, 0]), sun)) == pytest.approx(1.0, abs=1e-15)
    assert float(shadow_factor(ca.DM([0, R400, 0]), sun)) == pytest.approx(1.0, abs=1e-15)
    assert float(shadow_factor(ca.DM([-R400, 0, 0]), sun)) == pytest.approx(0.0, abs=1e-15)
    assert float(shadow_factor(ca.DM([-R400, 3e6, 0]), sun)) == pytest.approx(0.0, abs=1e-15)
    srp = SolarRadiationPressure(2, area_m2=0.10, sun_position=fixed_sun)
    assert np.linalg.norm(acceleration(srp, [-R400, 0.0, 0.0])) < 1e-22


def test_shadow_factor_monotonic_and_continuous_through_penumbra(shadow_sweep):
    angles, _, nu, _, a, b, c = shadow_sweep
    assert nu[0] == pytest.approx(1.0, abs=1e-12) and nu[-1] == pytest.approx(0.0, abs=1e-12)
    steps = np.diff(nu)
    assert np.all(steps <= 1e-15), "nu must fall monotonically on entering the shadow"
    # continuity: no step larger than the steepest slope (2/pi per Sun radius, at
    # mid-penumbra; dc/dangle = 1 here) allows over one sample spacing
    bound = 2 / np.pi / a.min() * np.diff(angles).max()
    print(f"\nshadow sweep: largest step {-steps.min():.3e} (bound {bound:.3e}) per "
          f"{np.degrees(np.diff(angles).max()):.1e} deg")
    assert -steps.min() <= 1.001 * bound
    penumbra = np.abs(c - b) <= a
    assert 0.05 < nu[penumbra].min() and nu[penumbra].max() < 0.95


def test_smooth_shadow_matches_exact_conical_fraction_away_from_transition(shadow_sweep):
    _, _, nu, exact, a, b, c = shadow_sweep
    u = (c - b) / a  # separation from mid-penumbra in Sun radii
    error = np.abs(nu - exact)
    inside = np.abs(u) <= 1.0
    print(f"\n|smooth - exact conical|: inside the penumbra {error[inside].max():.3f}; "
          + ", ".join(f"|c-b| >= {k}a: {error[np.abs(u) >= k].max():.1e}" for k in (2, 3, 4)))
    assert inside.sum() > 100
    assert error[inside].max() < 0.08
    assert error[np.abs(u) >= 2].max() < 5e-3
    assert error[np.abs(u) >= 3].max() < 3e-4
    assert error[np.abs(u) >= 4].max() < 2e-5


def test_shadow_width_sharpens_and_spreads():
    angles = np.radians(np.linspace(105.0, 115.0, 4001))
    r = in_plane_orbit(angles)
    sun = np.array([AU, 0.0, 0.0])
    exact, a, b, c = exact_conical_fraction(r, sun)
    outside = np.abs(c - b) >= 3 * a
    errors = {}
    for width in (0.3, 1.0, 3.0):
        rs, ss = ca.SX.sym("r", 3), ca.SX.sym("s", 3)
        fun = ca.Function("nu", [rs, ss], [shadow_factor(rs, ss, width)]).map(angles.size)
        nu = np.array(fun(r, np.tile(sun[:, None], (1, angles.size)))).ravel()
        assert np.all(np.diff(nu) <= 1e-15)
        errors[width] = np.abs(nu - exact)[outside].max()
    assert errors[0.3] < errors[1.0] < errors[3.0]


def test_srp_derivatives_finite_everywhere_and_match_finite_differences(shadow_sweep):
    srp = SolarRadiationPressure(1, area_m2=0.25, cr=1.3, sun_position=fixed_sun)
    fun, p = compiled(srp)
    angles, r_sweep, *_ = shadow_sweep
    _, _, b, _ = exact_conical_fraction(in_plane_orbit(np.array([0.0])), np.array([AU, 0, 0]))
    # exact alignment (sub-solar, anti-solar), the umbra/penumbra/sunlight edges and
    # mid-penumbra, plus the whole sweep
    a_sun = math.asin(SUN_RADIUS_M / AU)
    special = [0.0, math.pi, math.pi - b[0], math.pi - b[0] - a_sun, math.pi - b[0] + a_sun]
    points = np.hstack([in_plane_orbit(np.array(special)), r_sweep[:, ::10],
                        [[-R400], [0.0], [1e-9]]])
    many = fun.map(points.shape[1])
    results = many(points, np.zeros_like(points), 0.0, p)
    for value in results:
        assert np.all(np.isfinite(np.array(value))), "NaN/inf in SRP or its derivatives"
    # casadi's derivative against central differences at mid-penumbra (step 1 m
    # against a ~30 km wide transition)
    r_mid = in_plane_orbit(np.array([math.pi - b[0]]))[:, 0]
    jac_ad = np.array(fun(r_mid, np.zeros(3), 0.0, p)[1])
    jac_fd = central_differences(
        lambda x: np.array(fun(x, np.zeros(3), 0.0, p)[0]).ravel(), r_mid, 1.0)
    scale = np.abs(jac_ad).max()
    print(f"\nSRP d a/d r at mid-penumbra: max {scale:.3e} 1/s^2, "
          f"AD - FD {np.abs(jac_ad - jac_fd).max() / scale:.1e} relative")
    np.testing.assert_allclose(jac_ad, jac_fd, atol=1e-6 * scale)


def test_srp_parameters_and_types():
    srp = SolarRadiationPressure(2, area_m2=0.10, sun_position=moving_sun)
    assert [par.name for par in srp.parameters] == ["area2_m2", "cr2"]
    assert srp.parameters[1].nominal == DEFAULT_CR and srp.potential(None, None, None) is None
    assert srp.central is False
    # the same builder on numbers, SX and MX
    r, t = np.array([0.0, R400, 1e5]), 1e6
    p = {"m2_kg": 5.0, "area2_m2": 0.1, "cr2": 1.3}
    numeric = np.array(srp.acceleration(r, None, t, p)).ravel()
    for sym in (ca.SX, ca.MX):
        rs, ts = sym.sym("r", 3), sym.sym("t")
        f = ca.Function("f", [rs, ts], [srp.acceleration(rs, None, ts, p)])
        np.testing.assert_allclose(np.array(f(r, t)).ravel(), numeric, rtol=1e-14)
    expected = SOLAR_PRESSURE_N_M2 * 1.3 * 0.1 / 5.0
    assert np.linalg.norm(numeric) == pytest.approx(expected, rel=1e-4)
    with pytest.raises(ValueError):
        SolarRadiationPressure(3, area_m2=0.1, sun_position=fixed_sun)
    with pytest.raises(ValueError):
        SolarRadiationPressure(1, area_m2=0.1, sun_position=fixed_sun, shadow_width=0.0)
    with pytest.raises(TypeError):
        SolarRadiationPressure(1, area_m2=0.1, sun_position=None)


# --------------------------------------------------------------------------- atmosphere
VALLADO_PUBLISHED = [  # Vallado 4th ed. Table 8-4: h0 (km), rho0 (kg/m^3), H (km)
    (0, 1.225, 7.249), (25, 3.899e-2, 6.349), (30, 1.774e-2, 6.682),
    (40, 3.972e-3, 7.554), (50, 1.057e-3, 8.382), (60, 3.206e-4, 7.714),
    (70, 8.770e-5, 6.549), (80, 1.905e-5, 5.799), (90, 3.396e-6, 5.382),
    (100, 5.297e-7, 5.877), (110, 9.661e-8, 7.263), (120, 2.438e-8, 9.473),
    (130, 8.484e-9, 12.636), (140, 3.845e-9, 16.149), (150, 2.070e-9, 22.523),
    (180, 5.464e-10, 29.740), (200, 2.789e-10, 37.105), (250, 7.248e-11, 45.546),
    (300, 2.418e-11, 53.628), (350, 9.518e-12, 53.298), (400, 3.725e-12, 58.515),
    (450, 1.585e-12, 60.828), (500, 6.967e-13, 63.822), (600, 1.454e-13, 71.835),
    (700, 3.614e-14, 88.667), (800, 1.170e-14, 124.64), (900, 5.245e-15, 181.05),
    (1000, 3.019e-15, 268.00),
]


def density_at(model, heights_m, direction=(1.0, 0.0, 0.0), sun=fixed_sun, t=0.0):
    """Density at heights above the equator along ``direction`` (in the x-y plane)."""
    r = ca.SX.sym("r", 3)
    f = ca.Function("rho", [r], [model.density(r, t, sun)])
    unit = np.asarray(direction, float) / np.linalg.norm(direction)
    a = WGS84.equatorial_radius_m  # on the equator the geodetic height is |r| - a
    return np.array([float(f((a + h) * unit)) for h in np.atleast_1d(heights_m)])


def test_exponential_reproduces_vallado_table_nodes():
    model = ExponentialAtmosphere()
    assert len(VALLADO_TABLE_8_4) == len(VALLADO_PUBLISHED)
    # 1 um above each node: the height is exact to ~1e-9 m, so at the node itself it
    # may round into the band below
    above = 1e-6
    heights = [1e3 * h0 + above for h0, _, _ in VALLADO_PUBLISHED]
    expected = [rho0 * math.exp(-above / (1e3 * scale)) for _, rho0, scale in VALLADO_PUBLISHED]
    np.testing.assert_allclose(density_at(model, heights), expected, rtol=1e-12)
    # inside a band: rho0 exp(-(h - h0)/H), e.g. 420 km in the 400-450 km band, and
    # above the table: the 1000+ km band
    np.testing.assert_allclose(density_at(model, [420e3, 1200e3]),
                               [3.725e-12 * math.exp(-20 / 58.515),
                                3.019e-15 * math.exp(-200 / 268.0)], rtol=1e-12)


def test_exponential_band_boundaries_kink_with_small_jumps():
    model = ExponentialAtmosphere()
    jumps = []
    for h0, _, _ in VALLADO_PUBLISHED[1:]:
        below, above = density_at(model, [1e3 * h0 - 1e-6, 1e3 * h0 + 1e-6])
        jumps.append(abs(above / below - 1))
    print(f"\nVallado table: largest density jump at a band boundary {max(jumps):.2%} "
          f"(at {VALLADO_PUBLISHED[1 + int(np.argmax(jumps))][0]} km)")
    assert max(jumps) < 2e-3
    # the slope of ln rho jumps from -1/53.298 km to -1/58.515 km at 400 km
    r = ca.SX.sym("r", 3)
    dlog = ca.Function("d", [r], [ca.jacobian(ca.log(model.density(r, 0.0, None)), r)[0]])
    a = WGS84.equatorial_radius_m
    slopes = [float(dlog([a + h, 0, 0])) * 1e3 for h in (399.9e3, 400.1e3)]
    np.testing.assert_allclose(slopes, [-1 / 53.298, -1 / 58.515], rtol=1e-9)


def test_harris_priester_reproduces_table_3_8_nodes():
    model = HarrisPriesterAtmosphere()  # lag 30 deg: apex at RA 30 deg for the Sun at RA 0
    apex = (math.cos(math.radians(30)), math.sin(math.radians(30)), 0.0)
    antapex = tuple(-x for x in apex)
    heights = [1e3 * row[0] for row in HARRIS_PRIESTER_TABLE_3_8]
    assert len(heights) == 50 and heights[0] == 100e3 and heights[-1] == 1000e3
    # published nodes (g/km^3) spot-checked here independently of the module's table
    published = {100: (497400.0, 497400.0), 200: (255.7, 316.2), 400: (2.249, 7.492),
                 600: (0.08070, 0.6390), 800: (0.007069, 0.08059), 1000: (0.001150, 0.01810)}
    night = density_at(model, heights, antapex)
    day = density_at(model, heights, apex)
    for row, rho_m, rho_big in zip(HARRIS_PRIESTER_TABLE_3_8, night, day):
        assert rho_m == pytest.approx(row[1] * 1e-12, rel=1e-12)
        assert rho_big == pytest.approx(row[2] * 1e-12, rel=1e-12)
        if row[0] in published:
            assert (rho_m / 1e-12, rho_big / 1e-12) == pytest.approx(published[row[0]], rel=1e-12)


def test_harris_priester_interpolation_and_bulge():
    # M&G Sect. 3.5.2: rho_m(h) = rho_m(h_i) exp((h_i - h)/H_m),
    # H_m = (h_i - h_i+1) / ln(rho_m(h_i+1)/rho_m(h_i)); 400-420 km rows of Table 3.8
    h = 410e3
    scale_min = (400 - 420) / math.log(1.558 / 2.249)
    scale_max = (400 - 420) / math.log(5.684 / 7.492)
    rho_min = 2.249e-12 * math.exp((400 - 410) / scale_min)
    rho_max = 7.492e-12 * math.exp((400 - 410) / scale_max)
    lag = math.radians(30)
    for n in (2, 4, 6):
        model = HarrisPriesterAtmosphere(exponent=n)
        # 90 deg from the apex in the equator plane: cos^n(45 deg) = 2^(-n/2)
        side = (-math.sin(lag), math.cos(lag), 0.0)
        expected = rho_min + (rho_max - rho_min) * 0.5 ** (n / 2)
        assert density_at(model, [h], side)[0] == pytest.approx(expected, rel=1e-12)
    # the Sun's declination moves the apex: Sun at RA 0, Dec 20 deg, position at
    # the apex (RA 30 deg, Dec 20 deg) gets the day density
    dec = math.radians(20)
    sun = lambda t: AU * ca.vertcat(math.cos(dec), 0.0, math.sin(dec))  # noqa: E731
    apex = np.array([math.cos(dec) * math.cos(lag), math.cos(dec) * math.sin(lag), math.sin(dec)])
    sphere = Ellipsoid("sphere", WGS84.equatorial_radius_m, 0.0)  # height |r| - a everywhere
    model = HarrisPriesterAtmosphere(ellipsoid=sphere)
    r = ca.SX.sym("r", 3)
    f = ca.Function("rho", [r], [model.density(r, 0.0, sun)])
    assert float(f((sphere.equatorial_radius_m + h) * apex)) == pytest.approx(rho_max, rel=1e-12)


def test_harris_priester_outside_table_and_time_dependence():
    model = HarrisPriesterAtmosphere()
    direction = (0.3, -1.0, 0.0)
    heights = np.array([90e3, 100e3 - 1e-6, 100e3, 1000e3, 1000e3 + 1e-6, 1200e3])
    rho = density_at(model, heights, direction)
    assert np.all(np.diff(rho) < 0) and np.all(rho > 0)
    assert rho[2] / rho[1] == pytest.approx(1.0, abs=1e-8)  # continuous at 100 km
    assert rho[4] / rho[3] == pytest.approx(1.0, abs=1e-8)  # and at 1000 km
    # the density follows the moving Sun: it depends on t
    r, t = ca.SX.sym("r", 3), ca.SX.sym("t")
    assert ca.depends_on(model.density(r, t, moving_sun), t)
    assert not ca.depends_on(ExponentialAtmosphere().density(r, t, None), t)
    with pytest.raises(ValueError):
        HarrisPriesterAtmosphere(exponent=1.0)
    assert isinstance(atmosphere_model("harris-priester", exponent=6), HarrisPriesterAtmosphere)
    assert atmosphere_model("exponential").name == "exponential"
    with pytest.raises(ValueError):
        atmosphere_model("jacchia")
    with pytest.raises(TypeError):
        atmosphere_model("exponential", exponent=2)


# --------------------------------------------------------------------------- drag
def circular_equatorial(height_m=400e3):
    radius = WGS84.equatorial_radius_m + height_m
    return np.array([radius, 0.0, 0.0]), np.array([0.0, math.sqrt(GM_EARTH_M3_S2 / radius), 0.0])


def test_drag_magnitude_at_400_km():
    r, v = circular_equatorial()
    v_rel = v[1] - OMEGA_EARTH * r[0]  # prograde equatorial: v - omega R
    ballistic = 2.2 * 0.25 / 15.0
    drag = Drag(1, area_m2=0.25, cd=2.2, atmosphere=ExponentialAtmosphere())
    a = acceleration(drag, r, v)
    expected = 0.5 * 3.725e-12 * ballistic * v_rel**2  # Vallado node at 400 km
    np.testing.assert_allclose(a, [0.0, -expected, 0.0], rtol=1e-12, atol=1e-25)
    magnitudes = {"exponential": np.linalg.norm(a)}
    assert 1e-6 < magnitudes["exponential"] < 1e-5
    # Harris-Priester: the satellite at the antapex, then at the apex (r rotated)
    hp = Drag(1, area_m2=0.25, cd=2.2, atmosphere=HarrisPriesterAtmosphere(),
              sun_position=fixed_sun)
    for label, angle, rho in (("harris-priester night", 210.0, 2.249e-12),
                              ("harris-priester day", 30.0, 7.492e-12)):
        c, s = math.cos(math.radians(angle)), math.sin(math.radians(angle))
        rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
        magnitudes[label] = np.linalg.norm(acceleration(hp, rot @ r, rot @ v))
        assert magnitudes[label] == pytest.approx(0.5 * rho * ballistic * v_rel**2, rel=1e-12)
        assert 1e-7 < magnitudes[label] < 1e-5
    print("\ndrag at 400 km, A/m = 0.25/15 m^2/kg, Cd = 2.2: "
          + ", ".join(f"{k} {val:.3e}" for k, val in magnitudes.items()) + " m/s^2")


def test_drag_opposes_relative_velocity_and_corotation():
    drag = Drag(2, area_m2=DEFAULT_AREA_M2[2], atmosphere=HarrisPriesterAtmosphere(),
                sun_position=moving_sun)
    assert [par.name for par in drag.parameters] == ["area2_m2", "cd2"]
    assert drag.parameters[1].nominal == DEFAULT_CD
    r = np.array([3.1e6, -4.2e6, 4.3e6])
    r *= (R_EARTH_M + 450e3) / np.linalg.norm(r)
    v = np.cross([0.2, 0.5, 1.0], r)
    v *= 7.6e3 / np.linalg.norm(v)
    v_rel = np.array(relative_velocity(r, v)).ravel()
    np.testing.assert_allclose(v_rel, v - np.cross([0, 0, OMEGA_EARTH], r), rtol=1e-15)
    a = acceleration(drag, r, v, t=2e6)
    cosine = a @ v_rel / (np.linalg.norm(a) * np.linalg.norm(v_rel))
    assert cosine == pytest.approx(-1.0, abs=1e-14)
    # a satellite at rest in the rotating atmosphere feels no drag
    at_rest = np.cross([0, 0, OMEGA_EARTH], r)
    assert np.linalg.norm(acceleration(drag, r, at_rest, t=2e6)) == 0.0
    # the co-rotation term: prograde orbits see less wind than retrograde ones
    r0, v0 = circular_equatorial()
    expo = Drag(1, area_m2=0.25, atmosphere=ExponentialAtmosphere())
    pro, retro = (np.linalg.norm(acceleration(expo, r0, s * v0)) for s in (1, -1))
    wind = OMEGA_EARTH * r0[0]
    assert pro / retro == pytest.approx(((v0[1] - wind) / (v0[1] + wind)) ** 2, rel=1e-12)


def test_drag_derivatives_match_finite_differences():
    drag = Drag(1, area_m2=0.25, atmosphere=HarrisPriesterAtmosphere(), sun_position=moving_sun)
    fun, p = compiled(drag)
    r = np.array([4.0e6, 3.0e6, 4.1e6])
    r *= (R_EARTH_M + 410e3) / np.linalg.norm(r)  # inside the 400-420 km segment
    v = np.cross([0.1, -0.3, 1.0], r)
    v *= 7.65e3 / np.linalg.norm(v)
    t = 1e5
    _, jac_r, jac_v, jac_p = (np.array(x) for x in fun(r, v, t, p))
    value = lambda rr, vv, pp=p: np.array(fun(rr, vv, t, pp)[0]).ravel()  # noqa: E731
    for jac, fd in ((jac_r, central_differences(lambda x: value(x, v), r, 1.0)),
                    (jac_v, central_differences(lambda x: value(r, x), v, 1e-3)),
                    (jac_p, central_differences(lambda x: value(r, v, x), p, 1e-6))):
        assert np.all(np.isfinite(jac))
        np.testing.assert_allclose(jac, fd, atol=1e-6 * np.abs(jac).max())


def test_drag_builds_on_numbers_sx_and_mx():
    for atmosphere in (ExponentialAtmosphere(), HarrisPriesterAtmosphere()):
        drag = Drag(1, area_m2=0.25, atmosphere=atmosphere, sun_position=moving_sun)
        assert drag.central is False and drag.potential(None, None, None) is None
        r, v, t = np.array([0.0, -R400, 2e5]), np.array([7.0e3, 0.0, 2.0e3]), 3e6
        p = {"m1_kg": 15.0, "area1_m2": 0.25, "cd1": 2.2}
        numeric = np.array(drag.acceleration(r, v, t, p)).ravel()
        assert 1e-7 < np.linalg.norm(numeric) < 1e-5
        for sym in (ca.SX, ca.MX):
            rs, vs, ts = sym.sym("r", 3), sym.sym("v", 3), sym.sym("t")
            f = ca.Function("f", [rs, vs, ts], [drag.acceleration(rs, vs, ts, p)])
            np.testing.assert_allclose(np.array(f(r, v, t)).ravel(), numeric, rtol=1e-13)


def test_drag_and_srp_share_the_area_parameter():
    drag = Drag(1, area_m2=0.25, atmosphere=ExponentialAtmosphere())
    srp = SolarRadiationPressure(1, area_m2=0.25, sun_position=fixed_sun)
    merged = ParameterSet([*MASSES, *drag.parameters, *srp.parameters])
    assert merged.names == ("m1_kg", "m2_kg", "area1_m2", "cd1", "cr1")
    with pytest.raises(ValueError):  # two areas for one cannonball
        ParameterSet([*drag.parameters,
                      *SolarRadiationPressure(1, area_m2=0.3, sun_position=fixed_sun).parameters])
    with pytest.raises(ValueError):
        Drag(1, area_m2=0.25, atmosphere=HarrisPriesterAtmosphere())  # needs the Sun
    assert DEFAULT_AREA_M2 == {1: 0.25, 2: 0.10} and DEFAULT_CD == 2.2 and DEFAULT_CR == 1.3
    assert ASTRONOMICAL_UNIT_M == AU


@pytest.mark.parametrize("model", [ExponentialAtmosphere(), HarrisPriesterAtmosphere()],
                         ids=lambda m: m.name)
def test_kinks_change_sign_at_the_band_boundaries(model):
    """The atmosphere's kinks (where the density's slope jumps) are exactly its band
    boundaries: between 1 m below and 1 m above boundary i only entry i changes sign."""
    table = VALLADO_TABLE_8_4 if model.name == "exponential" else HARRIS_PRIESTER_TABLE_3_8[:-1]
    boundaries = [1e3 * row[0] for row in table[1:]]
    r = ca.SX.sym("r", 3)
    kinks = ca.Function("kinks", [r], [model.kinks(r, 0.0)])
    a = WGS84.equatorial_radius_m  # the geodetic height on the equator is |r| - a
    assert kinks.size1_out(0) == len(boundaries)
    for i, height in enumerate(boundaries):
        below = np.sign(np.asarray(kinks([a + height - 1.0, 0, 0])).ravel())
        above = np.sign(np.asarray(kinks([a + height + 1.0, 0, 0])).ravel())
        assert list(np.flatnonzero(below != above)) == [i]


def test_shadow_transition_and_its_rate_along_an_orbit():
    """The model's transition argument of radiation pressure is the shadow's (it changes
    sign at the shadow's edge, |x| < 1 in the penumbra) and its rate the time derivative
    along the motion: central differences of the argument over 0.1 s on a propagated fig07
    orbit, through a shadow crossing, agree to 1e-6 of the largest rate."""
    import tether_ocp
    from pathlib import Path

    from tether_ocp.dynamics.base import Scaling
    from tether_ocp.integrators.base import IntegratorSettings
    from tether_ocp.integrators.integration import Stepper

    scenario = tether_ocp.load_scenario(Path(__file__).parents[1] / "scenarios"
                                        / "fig07_perturbed_baseline.toml").updated(
        {"propagation": {"duration_s": 6000.0, "output_step_s": 10.0}})
    model, p, x0 = tether_ocp.prepare(scenario)
    f = ca.Function("f", [model.t, model.x, model.params.symbol],
                    [model.transition_expr, model.transition_rate_expr])
    settings, scaling = IntegratorSettings("dop853", 1e-13), Scaling.at_initial_state(model, x0, p)
    coarse = Stepper(model, settings, scaling, outputs=600).outputs(x0, p, 0.0, 6000.0)
    argument = np.asarray(f(10.0 * np.arange(1, 601)[None, :], coarse.T, p)[0])
    assert argument.shape == (2, 600)  # one per satellite
    k = np.flatnonzero(np.diff(np.sign(argument[0])))[0]  # a shadow edge after 10 (k + 1) s
    times = 10.0 * (k + 1) + 0.05 * np.arange(1, 401)  # 20 s through the edge
    fine = Stepper(model, settings, scaling, outputs=400).outputs(coarse[k], p,
                                                                   10.0 * (k + 1), 20.0)
    argument, rate = (np.asarray(v) for v in f(times[None, :], fine.T, p))
    differences = (argument[:, 2:] - argument[:, :-2]) / 0.1
    print(f"\nshadow edge near t = {times[0]:.0f} s: |x| down to {np.abs(argument).min():.2e}, "
          f"rate {np.abs(rate).max():.3f} 1/s")
    assert np.min(np.abs(argument)) < 1  # the run crosses the penumbra
    assert np.max(np.abs(differences - rate[:, 1:-1])) <= 1e-6 * np.max(np.abs(rate))
