"""Unicycle kinematics for the wheeled-robot DRMPC (seed 000).

State conventions (seed 000, "Overview of the System"):
  leader    xi_r = [x_r, y_r, theta_r], input u_r = [v_r, w_r]
  follower  xi_f = [x_f, y_f, theta_f], where (x_f, y_f) is the *head point*, a distance
            rho ahead of the wheel axle centre, input u_f = [v_f, w_f], and d_v a velocity
            disturbance along the heading (wheel slip / drift).

Follower head-point kinematics, derived rather than copied: the seed writes theta_r inside
B1, which is a typo (the follower's own heading drives its head point). With the axle centre
p_c and p_f = p_c + rho [cos theta_f, sin theta_f]:

    d/dt p_f = v_f [cos, sin] + rho w_f [-sin, cos] + d_v [cos, sin]

so  xi_f' = B1(theta_f) u_f + B2(theta_f) d_v  with
    B1 = [[cos, -rho sin], [sin, rho cos], [0, 1]],   B2 = [cos, sin, 0]^T.

Tracking error in the follower frame, p_rf = R(-theta_f)(p_r - p_f), theta_rf = theta_r - theta_f.
Differentiating, with d/dt R(-theta) = w_f J R(-theta) and J = [[0, 1], [-1, 0]]:

    p_rf' = [[0, w_f], [-w_f, 0]] p_rf + u_rf,
    u_rf  = [v_r cos theta_rf - v_f - d_v,  v_r sin theta_rf - rho w_f]

which is the seed's error dynamics for d_v = 0 (the MPC's nominal model, since the compound
input removes d_v). tests/test_models.py checks both against finite differences.
"""
import math

import numpy as np


def wrap_angle(a):
    """Wrap to (-pi, pi]."""
    return np.pi - np.mod(np.pi - a, 2.0 * np.pi)


def leader_rate(xi_r, u_r):
    """Seed 000 reference model xi_r' = f(xi_r, u_r)."""
    th = xi_r[2]
    return np.array([u_r[0] * np.cos(th), u_r[0] * np.sin(th), u_r[1]])


def leader_closed_form(xi_r0, u_r, t):
    """Exact leader state after time t at constant (v_r, w_r) (circle or straight line)."""
    x0, y0, th0 = xi_r0
    v, w = u_r
    th = th0 + w * t
    if abs(w) < 1e-12:
        return np.array([x0 + v * t * np.cos(th0), y0 + v * t * np.sin(th0), wrap_angle(th)])
    return np.array([x0 + v / w * (np.sin(th) - np.sin(th0)),
                     y0 - v / w * (np.cos(th) - np.cos(th0)),
                     wrap_angle(th)])


def B1(theta, rho):
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -rho * s], [s, rho * c], [0.0, 1.0]])


def B2(theta):
    return np.array([np.cos(theta), np.sin(theta), 0.0])


def follower_rate(xi_f, u_f, d_v, rho):
    """Head-point kinematics xi_f' = B1(theta_f) u_f + B2(theta_f) d_v."""
    th = xi_f[2]
    c, s = np.cos(th), np.sin(th)
    v, w = u_f[0] + d_v, u_f[1]
    return np.array([v * c - rho * w * s, v * s + rho * w * c, w])


def rk4_step(rate, x, dt, *args):
    k1 = rate(x, *args)
    k2 = rate(x + 0.5 * dt * k1, *args)
    k3 = rate(x + 0.5 * dt * k2, *args)
    k4 = rate(x + dt * k3, *args)
    return x + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def tracking_error(xi_r, xi_f):
    """p_rf = R(-theta_f)(p_r - p_f) and theta_rf = theta_r - theta_f (wrapped)."""
    c, s = np.cos(xi_f[2]), np.sin(xi_f[2])
    dx, dy = xi_r[0] - xi_f[0], xi_r[1] - xi_f[1]
    return np.array([c * dx + s * dy, -s * dx + c * dy]), wrap_angle(xi_r[2] - xi_f[2])


def error_rate(p_rf, theta_rf, u_r, u_f, rho, d_v=0.0):
    """Derived tracking-error dynamics (see module docstring); returns (p_rf', theta_rf')."""
    w_f = u_f[1]
    u_rf = np.array([u_r[0] * np.cos(theta_rf) - u_f[0] - d_v,
                     u_r[0] * np.sin(theta_rf) - rho * w_f])
    p_dot = np.array([w_f * p_rf[1], -w_f * p_rf[0]]) + u_rf
    return p_dot, u_r[1] - w_f


def input_error(theta_rf, u_r, u_f, rho):
    """u_rf of the seed's error dynamics (nominal, d_v = 0)."""
    return np.array([u_r[0] * np.cos(theta_rf) - u_f[0], u_r[0] * np.sin(theta_rf) - rho * u_f[1]])


def yaw_from_quaternion(x, y, z, w):
    """Heading of a planar pose from its orientation quaternion (node and offline replay share it)."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
