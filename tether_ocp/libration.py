"""Libration angles of the tether in the centre of mass's local frame.

Frame (AIAA 2004-5311 Fig. 2; DESIGN.md "Conventions"): r_hat radial out, h_hat
along the orbital angular momentum, theta_hat = h_hat x r_hat. The tether unit
vector e = d/|d| (from m1 to m2) has components

    e = cos(b) cos(a) r_hat + cos(b) sin(a) theta_hat + sin(b) h_hat,

a = alpha (in-plane), b = beta (out-of-plane); rates are relative to the frame.
Functions use casadi operations (numbers or symbols) unless they say numpy.
"""

from __future__ import annotations

from functools import lru_cache

import casadi as ca
import numpy as np


def local_frame(r_cm, v_cm):
    """Rows r_hat, theta_hat, h_hat (3x3) of the local frame of (r_cm, v_cm)."""
    r_hat = r_cm / ca.norm_2(r_cm)
    h = ca.cross(r_cm, v_cm)
    h_hat = h / ca.norm_2(h)
    return ca.horzcat(r_hat, ca.cross(h_hat, r_hat), h_hat).T


def frame_angular_velocity(r_cm, v_cm, a_cm):
    """Inertial angular velocity (rad/s, (3,)) of the local frame.

    omega = |h|/r^2 h_hat + r (a.h_hat)/|h| r_hat: the orbital rate plus the turn of
    the orbit plane about r_hat that an out-of-plane acceleration a_cm causes.
    """
    h = ca.cross(r_cm, v_cm)
    h_norm = ca.norm_2(h)
    h_hat = h / h_norm
    radius = ca.norm_2(r_cm)
    return h / radius**2 + radius * ca.dot(a_cm, h_hat) / h_norm * r_cm / radius


def tether_vector(r_cm, v_cm, a_cm, length, length_rate, alpha, beta, alpha_dot, beta_dot):
    """Tether vector d (m) and its inertial rate d' (m/s) from libration angles and rates.

    d' = L e_dot(relative to the frame) + omega_frame x d + L' e.
    """
    frame = local_frame(r_cm, v_cm).T  # columns r_hat, theta_hat, h_hat
    ca_, sa, cb, sb = ca.cos(alpha), ca.sin(alpha), ca.cos(beta), ca.sin(beta)
    e_local = ca.vertcat(cb * ca_, cb * sa, sb)
    e_local_rate = ca.vertcat(
        -sb * ca_ * beta_dot - cb * sa * alpha_dot,
        -sb * sa * beta_dot + cb * ca_ * alpha_dot,
        cb * beta_dot,
    )
    e = frame @ e_local
    d = length * e
    omega = frame_angular_velocity(r_cm, v_cm, a_cm)
    d_dot = length * (frame @ e_local_rate) + ca.cross(omega, d) + length_rate * e
    return d, d_dot


def libration_state(r_cm, v_cm, a_cm, d, d_dot):
    """(alpha, beta, alpha_dot, beta_dot), rad and rad/s, of the tether vector d (m) and
    its inertial rate d' (m/s): the inverse of :func:`tether_vector`.

    alpha = atan2(e_theta, e_r) in [-pi, pi], beta = atan2(e_h, hypot(e_r, e_theta));
    the rates are those of the angles in the rotating frame, from the local components
    of e' - omega_frame x e (a_cm, m/s^2, turns the frame about r_hat; see
    :func:`frame_angular_velocity`). Casadi operations: numbers or symbols.
    """
    frame = local_frame(r_cm, v_cm)
    length = ca.norm_2(d)
    e = d / length
    e_dot = d_dot / length - ca.dot(d, d_dot) / length**3 * d
    e_local = frame @ e
    e_local_rate = frame @ (e_dot - ca.cross(frame_angular_velocity(r_cm, v_cm, a_cm), e))
    alpha, beta = _angles(e_local)
    (e_r, e_t, e_h), (r_rate, t_rate, h_rate) = (
        (v[0], v[1], v[2]) for v in (e_local, e_local_rate))
    in_plane = e_r**2 + e_t**2
    alpha_dot = (e_r * t_rate - e_t * r_rate) / in_plane
    beta_dot = (in_plane * h_rate - e_h * (e_r * r_rate + e_t * t_rate)) / (
        ca.sqrt(in_plane) * (in_plane + e_h**2))
    return alpha, beta, alpha_dot, beta_dot


def _angles(e_local):
    """alpha, beta (rad) of a tether direction given in local components (r, theta, h)."""
    e_r, e_t, e_h = e_local[0], e_local[1], e_local[2]
    return ca.atan2(e_t, e_r), ca.atan2(e_h, ca.sqrt(e_r**2 + e_t**2))


@lru_cache(maxsize=1)
def _angles_function() -> ca.Function:
    r_cm, v_cm, d = (ca.SX.sym(name, 3) for name in ("r_cm", "v_cm", "d"))
    return ca.Function("libration_angles", [r_cm, v_cm, d],
                       list(_angles(local_frame(r_cm, v_cm) @ (d / ca.norm_2(d)))))


def libration_angles(r_cm: np.ndarray, v_cm: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """alpha in (-180, 180] and beta in [-90, 90], degrees, of states stacked in rows (numpy);
    the definition of :func:`libration_state`."""
    r_cm, v_cm, d = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (r_cm, v_cm, d))
    alpha, beta = (np.degrees(np.asarray(angle).ravel()) for angle in
                   _angles_function()(r_cm.T, v_cm.T, d.T))  # columns: evaluated for each
    alpha = np.where(alpha <= -180.0, alpha + 360.0, alpha)
    return alpha, beta
