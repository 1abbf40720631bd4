"""Libration angles of the tether in the centre of mass's local frame.

Frame (AIAA 2004-5311 Fig. 2; DESIGN.md "Conventions"): r_hat radial out, h_hat
along the orbital angular momentum, theta_hat = h_hat x r_hat. The tether unit
vector e = d/|d| (from m1 to m2) has components

    e = cos(b) cos(a) r_hat + cos(b) sin(a) theta_hat + sin(b) h_hat,

a = alpha (in-plane), b = beta (out-of-plane); rates are relative to the frame.
Functions use casadi operations (numbers or symbols) unless they say numpy.
"""

from __future__ import annotations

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


def libration_angles(r_cm: np.ndarray, v_cm: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """alpha in (-180, 180] and beta in [-90, 90], degrees, of states stacked in rows (numpy)."""
    r_cm, v_cm, d = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (r_cm, v_cm, d))
    r_hat = r_cm / np.linalg.norm(r_cm, axis=1, keepdims=True)
    h = np.cross(r_cm, v_cm)
    h_hat = h / np.linalg.norm(h, axis=1, keepdims=True)
    theta_hat = np.cross(h_hat, r_hat)
    e = d / np.linalg.norm(d, axis=1, keepdims=True)
    e_r, e_t, e_h = (np.sum(e * axis, axis=1) for axis in (r_hat, theta_hat, h_hat))
    beta = np.degrees(np.arctan2(e_h, np.hypot(e_r, e_t)))
    alpha = np.degrees(np.arctan2(e_t, e_r))
    alpha = np.where(alpha <= -180.0, alpha + 360.0, alpha)
    return alpha, beta
