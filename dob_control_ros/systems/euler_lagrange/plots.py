"""Figures of the Euler-Lagrange runs (seed 003): the PHANToM CTC experiment (like Figs. 6-11) and the
NDOB 4-channel teleoperation (like Figs. 14-18). Plain arrays in, PNGs out (Agg canvas, no pyplot).
"""
import os

import numpy as np

from dob_control_ros.evaluation.plots import new_figure as _new, save_figure as _save, shade_window as _shade_window


def _window(ax, series, t):
    _shade_window(ax, series.get('window_start_s'), t, series.get('window_end_s'))


def make_ctc_plots(out_dir, s):
    os.makedirs(out_dir, exist_ok=True)
    paths = []
    t, names = s['t'], s['names']
    n = len(names)
    fig, ax = _new(n, 2, figsize=(11.0, 3.2 * n))
    for j, name in enumerate(names):
        a = ax[j][0]
        a.plot(t, s['qr'][:, j], 'k--', lw=1.0, label='reference q_r')
        a.plot(t, s['q'][:, j], lw=1.0, label=f"q ({s['observer']})")
        a.set_ylabel(f'{name} [rad]')
        a.legend(loc='upper right', fontsize=8)
        _window(a, s, t)
        b = ax[j][1]
        b.plot(t, s['q'][:, j] - s['qr'][:, j], lw=0.8)
        b.set_ylabel(f'{name} error q - q_r [rad]')
        _window(b, s, t)
    ax[-1][0].set_xlabel('t [s]')
    ax[-1][1].set_xlabel('t [s]')
    fig.suptitle(f"CTC + {s['observer']}: positions and tracking errors (seed 003 Figs. 6-9)")
    paths.append(_save(fig, os.path.join(out_dir, 'tracking.png')))

    fig, ax = _new(n, 2, figsize=(11.0, 3.2 * n))
    for j, name in enumerate(names):
        a = ax[j][0]
        # The lumped disturbance exists only where the plant published sim_truth (every Nth sample).
        f = np.isfinite(s['lumped'][:, j])
        a.plot(t[f], s['lumped'][f, j], 'k', lw=1.0, label='lumped disturbance tau_d')
        if s['observer'] != 'none':
            a.plot(t, s['tau_hat'][:, j], lw=0.8, label='estimate tau_hat')
        a.set_ylabel(f'{name} [N m]')
        a.legend(loc='upper right', fontsize=8)
        _window(a, s, t)
        b = ax[j][1]
        if s['observer'] != 'none':
            b.plot(t[f], s['tau_hat'][f, j] - s['lumped'][f, j], lw=0.8)
        b.set_ylabel(f'{name} estimation error [N m]')
        _window(b, s, t)
    ax[-1][0].set_xlabel('t [s]')
    ax[-1][1].set_xlabel('t [s]')
    fig.suptitle(f"{s['observer']}: disturbance tracking (seed 003 Figs. 10-11)")
    paths.append(_save(fig, os.path.join(out_dir, 'disturbance.png')))
    paths.append(period_plot(out_dir, s))
    return paths


def period_plot(out_dir, s):
    fig, ax = _new(1, 1, figsize=(7.0, 3.5))
    d = np.asarray(s.get('control_periods', []), dtype=float) * 1e3
    a = ax[0][0]
    if d.size:
        a.hist(np.clip(d, 0, 5 * s['period'] * 1e3), bins=100, log=True)
    a.axvline(s['period'] * 1e3, color='k', ls='--', lw=0.8)
    a.set_xlabel('controller tick period [ms] (clipped at 5 periods)')
    a.set_ylabel('ticks')
    return _save(fig, os.path.join(out_dir, 'control_period.png'))


def make_teleop_plots(out_dir, s):
    os.makedirs(out_dir, exist_ok=True)
    paths = []
    t = s['t']
    labels = ('x1', 'x2')
    fig, ax = _new(2, 2, figsize=(11.0, 6.5))
    for i, lab in enumerate(labels):
        a = ax[i][0]
        a.plot(t, s['xm'][:, i], lw=1.0, label='master x_m')
        a.plot(t, s['xs'][:, i], lw=1.0, label='slave x_s')
        a.set_ylabel(f'{lab} [m]')
        a.legend(loc='upper right', fontsize=8)
        b = ax[i][1]
        b.plot(t, s['xm'][:, i] - s['xs'][:, i], lw=0.8)
        b.set_ylabel(f'{lab} error x_m - x_s [m]')
        _window(b, s, t)
    for a in ax[-1]:
        a.set_xlabel('t [s]')
    fig.suptitle(f"teleoperation ({'NDOB' if s['observer'] else 'no DOB'}): positions, position error (Figs. 14-15)")
    paths.append(_save(fig, os.path.join(out_dir, 'positions.png')))

    fig, ax = _new(2, 1, figsize=(8.0, 6.0))
    for i, lab in enumerate(labels):
        a = ax[i][0]
        a.plot(t, s['fh'][:, i], lw=1.0, label='f_h (operator on master)')
        a.plot(t, s['fe'][:, i], lw=1.0, label='f_e (slave on environment)')
        a.set_ylabel(f'{lab} force [N]')
        a.legend(loc='upper right', fontsize=8)
    ax[-1][0].set_xlabel('t [s]')
    fig.suptitle('force tracking (Fig. 16)')
    paths.append(_save(fig, os.path.join(out_dir, 'forces.png')))

    for side, fig_no in (('slave', 17), ('master', 18)):
        fig, ax = _new(2, 1, figsize=(8.0, 6.0))
        for i, lab in enumerate(labels):
            a = ax[i][0]
            a.plot(t, s[f'fd_{side}'][:, i], 'k', lw=1.0, label=f'lumped f_d ({side})')
            if s['observer']:
                a.plot(t, s[f'fd_hat_{side}'][:, i], lw=0.8, label='NDOB estimate')
            a.set_ylabel(f'{lab} [N]')
            a.legend(loc='upper right', fontsize=8)
            _window(a, s, t)
        ax[-1][0].set_xlabel('t [s]')
        fig.suptitle(f'disturbance tracking at the {side} (Fig. {fig_no})')
        paths.append(_save(fig, os.path.join(out_dir, f'disturbance_{side}.png')))
    paths.append(period_plot(out_dir, s))
    return paths
