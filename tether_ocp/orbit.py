"""Keplerian orbital elements to inertial position and velocity.

Written with casadi operations, so it evaluates on numbers and on symbols (the
sensitivity layer differentiates the initial state).
"""

from __future__ import annotations

import casadi as ca


def elements_to_state(
    semi_major_axis_m, eccentricity, inclination_rad, raan_rad, arg_perigee_rad,
    true_anomaly_rad, gm_m3_s2,
) -> tuple[ca.DM | ca.SX, ca.DM | ca.SX]:
    """Position (m) and velocity (m/s) in the inertial frame from osculating elements.

    Standard perifocal-to-inertial rotation R3(-raan) R1(-i) R3(-argp); see Vallado,
    *Fundamentals of Astrodynamics and Applications*, algorithm COE2RV.
    """
    e, nu = eccentricity, true_anomaly_rad
    semi_latus = semi_major_axis_m * (1 - e**2)
    radius = semi_latus / (1 + e * ca.cos(nu))
    r_pqw = ca.vertcat(radius * ca.cos(nu), radius * ca.sin(nu), 0)
    speed = ca.sqrt(gm_m3_s2 / semi_latus)
    v_pqw = ca.vertcat(-speed * ca.sin(nu), speed * (e + ca.cos(nu)), 0)
    rotation = _rot3(-raan_rad) @ _rot1(-inclination_rad) @ _rot3(-arg_perigee_rad)
    return rotation @ r_pqw, rotation @ v_pqw


def _rot1(angle):
    c, s = ca.cos(angle), ca.sin(angle)
    return ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, c, s), ca.horzcat(0, -s, c))


def _rot3(angle):
    c, s = ca.cos(angle), ca.sin(angle)
    return ca.vertcat(ca.horzcat(c, s, 0), ca.horzcat(-s, c, 0), ca.horzcat(0, 0, 1))
