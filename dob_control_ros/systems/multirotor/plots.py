"""Figures of a multirotor run (seed 002): position against the reference per axis, the disturbance estimate,
the solve times. Plain arrays in, one PNG out per function (Agg canvas, no pyplot)."""
import os

import numpy as np

from dob_control_ros.evaluation.plots import new_figure as _new, save_figure as _save, shade_window as _shade


def plot_positions(path, t, pos, ref, window_start_s=None):
    fig, axes = _new(3, 1, figsize=(7.0, 7.0), sharex=True)
    for i, ax_name in enumerate('xyz'):
        ax = axes[i, 0]
        ax.plot(t, ref[:, i], '--', color='tab:red', label='reference')
        ax.plot(t, pos[:, i], color='tab:blue', label='odometry')
        _shade(ax, window_start_s, t)
        ax.set_ylabel(f'{ax_name} [m]')
        ax.grid(True, alpha=0.3)
    axes[0, 0].legend(loc='best', fontsize=8)
    axes[0, 0].set_title('Position against the reference')
    axes[2, 0].set_xlabel('t [s]')
    return _save(fig, path)


def plot_estimate(path, t, d_hat):
    fig, axes = _new()
    ax = axes[0, 0]
    for i, ax_name in enumerate('xyz'):
        ax.plot(t, d_hat[:, i], label=f'd_hat {ax_name}')
    ax.set_xlabel('t [s]')
    ax.set_ylabel('F_ext / m [m/s^2]')
    ax.grid(True, alpha=0.3)
    ax.legend(loc='best', fontsize=8)
    ax.set_title('Disturbance estimate')
    return _save(fig, path)


def plot_solve_times(path, solve):
    fig, axes = _new()
    ax = axes[0, 0]
    s = 1e3 * np.asarray(solve, dtype=float)
    s = s[np.isfinite(s)]
    if s.size:
        ax.hist(s, bins=50, color='tab:blue')
    ax.set_xlabel('solve time [ms]')
    ax.set_ylabel('ticks')
    ax.grid(True, alpha=0.3)
    ax.set_title('MPC solve time')
    return _save(fig, path)


def make_plots(out_dir, series):
    os.makedirs(out_dir, exist_ok=True)
    j = lambda name: os.path.join(out_dir, name)  # noqa: E731
    return [plot_positions(j('positions.png'), series['t'], series['pos'], series['ref'], series['window_start_s']),
            plot_estimate(j('disturbance_estimate.png'), series['t'], series['d_hat']),
            plot_solve_times(j('solve_time.png'), series['solve'])]
