"""Figures of a C-NRIC arm run (seed 001): Fig. 5's rows per joint and the contact force (Fig. 7).
Plain arrays in, PNGs out (Agg canvas, no pyplot)."""
import os

from dob_control_ros.evaluation.plots import new_figure as _new, save_figure as _save, shade_window
from dob_control_ros.systems.euler_lagrange.plots import period_plot


def _window(ax, series, t):
    shade_window(ax, series.get('window_start_s'), t, series.get('window_end_s'))


def make_arm_plots(out_dir, s):
    """C-NRIC arm run (seed 001): the rows of Fig. 5 (q_d vs q_r, q_r - q_d, e_nr with its bounds, G^T mu*)
    per joint, and the contact force with tau_a (and lambda in torque_limit mode, Fig. 7)."""
    os.makedirs(out_dir, exist_ok=True)
    paths = []
    t, names = s['t'], s['names']
    n = len(names)
    lo, up = s['enr_bounds']
    fig, ax = _new(n, 4, figsize=(16.0, 2.4 * n))
    for j, name in enumerate(names):
        a = ax[j]
        a[0].plot(t, s['q_d'][:, j], 'k--', lw=1.0, label='q_d')
        a[0].plot(t, s['q_r'][:, j], lw=1.0, label='q_r')
        a[0].set_ylabel(f'{name} [rad]')
        a[1].plot(t, s['q_r'][:, j] - s['q_d'][:, j], lw=0.8)
        a[1].set_ylabel('q_r - q_d [rad]')
        a[2].plot(t, s['e_nr'][:, j], lw=0.8)
        if s['mode'] == 'enr_bounds':
            a[2].axhline(lo[j], color='r', ls=':', lw=0.8)
            a[2].axhline(up[j], color='r', ls=':', lw=0.8)
        a[2].set_ylabel('e_nr [rad]')
        a[3].plot(t, s['gtmu'][:, j], lw=0.8)
        a[3].set_ylabel('G^T mu* [N m]')
        for b in a:
            _window(b, s, t)
    ax[0][0].legend(loc='upper right', fontsize=8)
    for b in ax[-1]:
        b.set_xlabel('t [s]')
    fig.suptitle(f"C-NRIC ({s['mode']}): tracking, e_nr and constraint force (seed 001 Fig. 5 rows)")
    paths.append(_save(fig, os.path.join(out_dir, 'cnric_joints.png')))

    rows = 3 if s['mode'] == 'torque_limit' else 2
    fig, ax = _new(rows, 1, figsize=(10.0, 2.8 * rows))
    ax[0][0].plot(s['contact_t'], s['contact_f'], lw=1.0)
    ax[0][0].set_ylabel('contact force [N]')
    for j, name in enumerate(names):
        ax[1][0].plot(t, s['tau_a'][:, j], lw=0.8, label=name)
    ax[1][0].set_ylabel('tau_a [N m]')
    ax[1][0].legend(loc='upper right', fontsize=7, ncol=n)
    if rows == 3:
        for j, name in enumerate(names):
            ax[2][0].plot(t, s['lam'][:, j], lw=0.8, label=name)
        ax[2][0].set_ylabel('lambda*')
    ax[-1][0].set_xlabel('t [s]')
    fig.suptitle(f"C-NRIC ({s['mode']}): contact force and robust input (seed 001 Figs. 5, 7)")
    paths.append(_save(fig, os.path.join(out_dir, 'cnric_contact.png')))
    paths.append(period_plot(out_dir, s))
    return paths
