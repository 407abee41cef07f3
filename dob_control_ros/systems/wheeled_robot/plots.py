"""Figures of a wheeled-robot DRMPC run, like the seed-000 result slides.

Every function takes plain arrays (not a bag) and writes one PNG, so each is testable on its
own. Rendering uses the Agg canvas directly (no pyplot, no display, no global state).
"""
import os

import numpy as np

from dob_control_ros.evaluation.plots import (as_array as _arr, mark_no_data as _no_data, new_figure as _new,
                                              save_figure as _save, shade_window as _shade_window)

PLOT_NAMES = ('trajectory.png', 'tracking_error.png', 'disturbance.png', 'solve_time.png',
              'inputs.png')


def plot_trajectory(path, leader_xy, follower_xy, title='Trajectory'):
    """x-y path of the virtual leader and of the follower head point, start markers."""
    leader = np.asarray(leader_xy, dtype=float).reshape(-1, 2)
    follower = np.asarray(follower_xy, dtype=float).reshape(-1, 2)
    fig, ax = _new(figsize=(6.0, 6.0))
    ax = ax[0, 0]
    if leader.size:
        ax.plot(leader[:, 0], leader[:, 1], '--', color='tab:red', label='leader (reference)')
        ax.plot(leader[0, 0], leader[0, 1], 'o', color='tab:red', label='leader start')
    if follower.size:
        ax.plot(follower[:, 0], follower[:, 1], '-', color='tab:blue', label='follower head point')
        ax.plot(follower[0, 0], follower[0, 1], 's', color='tab:blue', label='follower start')
    if not leader.size and not follower.size:
        _no_data(ax, 'poses')
    ax.set_xlabel('x [m]')
    ax.set_ylabel('y [m]')
    ax.set_aspect('equal', adjustable='datalim')
    ax.grid(True, alpha=0.3)
    ax.set_title(title)
    if leader.size or follower.size:
        ax.legend(loc='best', fontsize=8)
    return _save(fig, path)


def plot_tracking_error(path, t, error, window_start_s=None, window_end_s=None):
    """||p_rf|| vs time with the check window shaded."""
    t, e = _arr(t), _arr(error)
    fig, ax = _new()
    ax = ax[0, 0]
    if t.size:
        ax.plot(t, e, color='tab:blue', label='||p_rf||')
        _shade_window(ax, window_start_s, t, window_end_s)
        ax.legend(loc='best', fontsize=8)
    else:
        _no_data(ax, 'tracking samples')
    ax.set_xlabel('t [s]')
    ax.set_ylabel('position error [m]')
    ax.grid(True, alpha=0.3)
    ax.set_title('Tracking error')
    return _save(fig, path)


def plot_disturbance(path, t, d_true, d_hat, window_start_s=None, window_end_s=None):
    """True vs estimated d_v (top) and the estimation error d_v - d_hat (bottom)."""
    t, d, dh = _arr(t), _arr(d_true), _arr(d_hat)
    fig, axes = _new(2, 1, figsize=(7.0, 6.0), sharex=True)
    top, bottom = axes[0, 0], axes[1, 0]
    if t.size:
        top.plot(t, d, color='tab:red', label='actual d_v')
        top.plot(t, dh, '--', color='tab:blue', label='estimated d_v')
        bottom.plot(t, d - dh, color='tab:purple', label='estimation error')
        for ax in (top, bottom):
            _shade_window(ax, window_start_s, t, window_end_s)
            ax.legend(loc='best', fontsize=8)
    else:
        _no_data(top, 'disturbance samples')
    top.set_ylabel('d_v [m/s]')
    bottom.set_ylabel('d_v - d_hat [m/s]')
    bottom.set_xlabel('t [s]')
    for ax in (top, bottom):
        ax.grid(True, alpha=0.3)
    top.set_title('Disturbance estimation')
    return _save(fig, path)


def plot_solve_time(path, t, solve_time_s, control_period=None):
    """MPC solve time per tick vs time (with the control period delta) and a histogram."""
    t, s = _arr(t), _arr(solve_time_s)
    fig, axes = _new(1, 2, figsize=(10.0, 4.0), gridspec_kw={'width_ratios': [2, 1]})
    left, right = axes[0, 0], axes[0, 1]
    if t.size:
        left.plot(t, s * 1e3, '.', ms=3, color='tab:blue', label='solve time')
        right.hist(s * 1e3, bins=min(50, max(5, s.size // 5)), color='tab:blue', alpha=0.8)
        if control_period:
            left.axhline(control_period * 1e3, color='tab:red', ls='--',
                         label=f'delta = {control_period * 1e3:g} ms')
            right.axvline(control_period * 1e3, color='tab:red', ls='--')
        left.legend(loc='best', fontsize=8)
    else:
        _no_data(left, 'solve times')
    left.set_xlabel('t [s]')
    left.set_ylabel('solve time [ms]')
    right.set_xlabel('solve time [ms]')
    right.set_ylabel('ticks')
    left.grid(True, alpha=0.3)
    left.set_title('MPC solve time')
    return _save(fig, path)


def plot_inputs(path, t, v, w, a, b):
    """Executed (v, w) inside the diamond |v|/a + |w|/b <= 1, and v, w vs time."""
    t, v, w = _arr(t), _arr(v), _arr(w)
    fig, axes = _new(1, 2, figsize=(11.0, 4.5))
    left, right = axes[0, 0], axes[0, 1]
    if a and b:
        left.plot([a, 0, -a, 0, a], [0, b, 0, -b, 0], '-', color='tab:red',
                  label='|v|/a + |w|/b = 1')
    if v.size:
        inside = np.abs(v) / a + np.abs(w) / b <= 1.0 + 1e-6 if (a and b) else np.ones(v.size, bool)
        left.plot(v[inside], w[inside], '.', ms=3, color='tab:blue', label='executed')
        if np.any(~inside):
            left.plot(v[~inside], w[~inside], 'x', color='k', label='outside the set')
        right.plot(t, v, color='tab:blue', label='v [m/s]')
        right.plot(t, w, color='tab:orange', label='w [rad/s]')
        right.legend(loc='best', fontsize=8)
    else:
        _no_data(right, 'commands')
    left.set_xlabel('v [m/s]')
    left.set_ylabel('w [rad/s]')
    left.set_aspect('equal', adjustable='datalim')
    left.grid(True, alpha=0.3)
    left.legend(loc='best', fontsize=8)
    left.set_title('Executed inputs and input set')
    right.set_xlabel('t [s]')
    right.grid(True, alpha=0.3)
    right.set_title('Executed command')
    return _save(fig, path)


def make_wmr_plots(out_dir, series):
    """All figures from the series dict that checks.compute builds; returns the PNG paths."""
    os.makedirs(out_dir, exist_ok=True)
    j = lambda name: os.path.join(out_dir, name)  # noqa: E731
    s = series
    return [
        plot_trajectory(j('trajectory.png'), s.get('leader_xy'), s.get('follower_xy')),
        plot_tracking_error(j('tracking_error.png'), s.get('tracking_t'), s.get('tracking_err'),
                            s.get('window_start_s'), s.get('window_end_s')),
        plot_disturbance(j('disturbance.png'), s.get('est_t'), s.get('est_true'),
                         s.get('est_hat'), s.get('window_start_s'), s.get('window_end_s')),
        plot_solve_time(j('solve_time.png'), s.get('solve_t'), s.get('solve_time'),
                        s.get('control_period')),
        plot_inputs(j('inputs.png'), s.get('cmd_t'), s.get('cmd_v'), s.get('cmd_w'),
                    s.get('a'), s.get('b')),
    ]
