#!/usr/bin/env python3
"""Multirotor MPC benchmarks (seed 002), in process, no ROS: the nodes' own loop objects in closed loop with the
nonlinear quadrotor plant (models/multirotor.py: rigid body + attitude loop at 400 Hz), the observer at 100 Hz.

    .venv/bin/python benchmarks/bench_multirotor.py solvers   [--ticks 1500]
    .venv/bin/python benchmarks/bench_multirotor.py horizons  [--seconds 12] [--plot out.png] [--reference aggressive]

solvers: one closed-loop run per controller on the sinusoid under parameter uncertainty (scenario
multirotor_sinusoid_*), every solve timed: the linear MPC condensed and sparse on ProxSuite, the same condensed
QPs re-solved by OSQP (the second QP solver, on the recorded problems of the same run: ratio OSQP / ProxSuite),
and the NMPC with real-time iterations and with full SQP. Prints p50 / p99 / max and the tracking RMS.

horizons: the horizon sweep N = 5..40 for both controllers on the same run: tracking RMS after 4 s and the solve
time p50, one table (and one plot with --plot): the seed's "performance saturates, computation grows".
"""
import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))

from dob_control_ros.models.multirotor import (AttitudeController, QuadrotorBody, QuadrotorParams,  # noqa: E402
                                               QuadrotorState, quat_to_rot, rot_to_euler_zyx)
from dob_control_ros.systems.multirotor.loops import OdometrySample, model_input  # noqa: E402
from dob_control_ros.systems.multirotor.schema import MPC_PARAMS, make_mpc_loop, make_observer_loop  # noqa: E402

NOMINAL_MASS = 0.68


REFERENCES = {'sinusoid': {'reference.type': 'sinusoid', 'reference.amplitude': [1.0, 1.0, 0.0],
                            'reference.frequency': 0.5},
              'aggressive': {'reference.type': 'figure_eight', 'reference.amplitude': [2.0, 2.0, 0.0],
                             'reference.frequency': 1.0}}
REFERENCE = 'sinusoid'


def params(**over):
    p = {q.name: q.default for q in MPC_PARAMS}
    p.update({**REFERENCES[REFERENCE], 'solve_time_budget_s': 1.0})   # no time-outs: every solve used and timed
    p.update(over)
    return p


def closed_loop(p, seconds, record_qp=False):
    """(tracking RMS after 4 s [m], solve times [s], recorded QPs) of one run under the tracking scenarios'
    uncertainty: 20 % heavier, -10 % thrust coefficient, 0.2 N of wind along x."""
    true = QuadrotorParams(mass=NOMINAL_MASS * 1.2, k_n=8.54858e-6 * 0.9)
    body, att = QuadrotorBody(true), AttitudeController(true)
    loop, obs = make_mpc_loop(p), make_observer_loop(p)
    wind = np.array([0.2, 0.0, 0.0])
    x = QuadrotorState(p=np.array([0.0, 0.0, 1.0])).vector()
    yaw_ref, prev, cmd = 0.0, None, None
    errs, times, qps = [], [], []
    lmpc = getattr(loop.mpc, 'lmpc', None)
    for k in range(int(seconds / 0.01)):
        phi, theta, psi = rot_to_euler_zyx(quat_to_rot(x[6:10]))
        s = OdometrySample(k * 10_000_000, x[0:3].copy(), x[3:6].copy(), phi, theta, psi)
        d = obs.step(s, model_input(cmd, prev, NOMINAL_MASS, 9.8066) if cmd else None).d_hat
        if record_qp and lmpc is not None:
            qps.append((s.model_state(), d.copy(), loop.u_prev.copy(), loop.reference_horizon(s.stamp_ns) if loop.start_ns is not None
                        else None))
        res = loop.step(s, d)
        times.append(res.solve_time_s)
        cmd, prev = res.command, s
        if k * 0.01 >= 4.0:
            errs.append(x[0:3] - res.reference[:3])
        for _ in range(4):
            yaw_ref += cmd[2] * 0.0025
            x = body.step(x, att.rotor_speeds_squared(x, cmd[0], cmd[1], yaw_ref, cmd[2], cmd[3]), wind, 0.0025)
    e = np.array(errs)
    return float(np.sqrt(np.mean(np.sum(e ** 2, axis=1)))), np.array(times), qps


def pct(t):
    return ' / '.join(f'{1e3 * v:.3f}' for v in (np.median(t), np.percentile(t, 99), np.max(t)))


def osqp_times(p, qps):
    """The same condensed QPs (recorded states, d, previous inputs) solved by OSQP, warm-started as ProxSuite is."""
    import osqp
    import scipy.sparse as sp
    from dob_control_ros.controllers.multirotor_lmpc import reference_targets
    loop = make_mpc_loop(p)
    mpc = loop.mpc.lmpc
    N = mpc.N
    solver = osqp.OSQP()
    solver.setup(sp.csc_matrix(np.triu(mpc.H)), np.zeros(N * 3), sp.eye(N * 3, format='csc'),
                 np.tile(mpc.u_min, N), np.tile(mpc.u_max, N), verbose=False, eps_abs=1e-6, eps_rel=1e-6,
                 polishing=False)
    times = []
    for x0, d, u_prev, horizon in qps:
        if horizon is None:
            continue
        ref_p, ref_v, ref_a = horizon
        x_ss, u_ss = reference_targets(mpc.model, ref_p, ref_v, ref_a, d)
        e = np.zeros(N * 3)
        e[:3] = u_prev
        free = mpc.Sx @ x0 + mpc.Sd @ d
        t0 = time.perf_counter()
        g = mpc.Su.T @ mpc.Qbar @ (free - x_ss[1:N + 1].reshape(-1)) - mpc.Rbar @ u_ss[:N].reshape(-1) \
            - mpc.D.T @ mpc.Rdbar @ e
        solver.update(q=g)
        solver.solve()
        times.append(time.perf_counter() - t0)
    return np.array(times)


def solvers(args):
    print(f'closed loop, reference {REFERENCE}, 20 % mass and -10 % thrust errors, 0.2 N wind; '
          f'{args.seconds} s at 100 Hz')
    print(f"{'controller':<34} {'tracking RMS [m]':>17}   solve p50 / p99 / max [ms]")
    base = None
    for label, over in (('linear, condensed (ProxSuite)', {}),
                        ('linear, sparse (ProxSuite)', {'linear.formulation': 'sparse'}),
                        ('nonlinear, RTI', {'controller.type': 'nonlinear'}),
                        ('nonlinear, full SQP', {'controller.type': 'nonlinear', 'nonlinear.mode': 'sqp'})):
        rms, t, qps = closed_loop(params(**over), args.seconds, record_qp=not over)
        print(f'{label:<34} {rms:>17.4f}   {pct(t)}')
        if not over:
            base = (t, qps)
    t_osqp = osqp_times(params(), base[1])
    print(f"{'linear, condensed (OSQP, same QPs)':<34} {'-':>17}   {pct(t_osqp)}   "
          f'(median OSQP / ProxSuite = {np.median(t_osqp) / np.median(base[0]):.2f})')


def horizons(args):
    rows = []
    print(f"{'N':>4} {'linear RMS [m]':>15} {'solve p50 [ms]':>15} {'nonlinear RMS [m]':>18} {'solve p50 [ms]':>15}")
    for N in (5, 10, 15, 20, 30, 40):
        lin = closed_loop(params(**{'mpc.horizon': N}), args.seconds)
        non = closed_loop(params(**{'controller.type': 'nonlinear', 'nonlinear.horizon': N}), args.seconds)
        rows.append((N, lin[0], np.median(lin[1]), non[0], np.median(non[1])))
        print(f'{N:>4} {lin[0]:>15.4f} {1e3 * rows[-1][2]:>15.3f} {non[0]:>18.4f} {1e3 * rows[-1][4]:>15.3f}')
    if args.plot:
        from dob_control_ros.evaluation.plots import new_figure, save_figure
        r = np.array(rows)
        fig, ax = new_figure()
        ax = ax[0, 0]
        ax.plot(r[:, 0], r[:, 1], 'o-', color='tab:blue', label='linear MPC: tracking RMS')
        ax.plot(r[:, 0], r[:, 3], 's-', color='tab:red', label='nonlinear MPC: tracking RMS')
        ax.set_xlabel('horizon N (steps of 0.1 s)')
        ax.set_ylabel('tracking RMS [m]')
        ax2 = ax.twinx()
        ax2.plot(r[:, 0], 1e3 * r[:, 2], 'o--', color='tab:blue', alpha=0.5, label='linear: solve p50')
        ax2.plot(r[:, 0], 1e3 * r[:, 4], 's--', color='tab:red', alpha=0.5, label='nonlinear: solve p50')
        ax2.set_ylabel('solve time p50 [ms]')
        ax.legend(loc='upper center', fontsize=8)
        ax2.legend(loc='upper right', fontsize=8)
        ax.set_title('Horizon sweep: tracking saturates, computation grows')
        print('plot:', save_figure(fig, args.plot))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('what', choices=('solvers', 'horizons'))
    ap.add_argument('--seconds', type=float, default=12.0)
    ap.add_argument('--plot')
    ap.add_argument('--reference', choices=sorted(REFERENCES), default='sinusoid',
                    help="sinusoid 1 m at 0.5 rad/s, or 'aggressive': the figure-eight of 2 m at 1 rad/s")
    args = ap.parse_args()
    global REFERENCE
    REFERENCE = args.reference
    solvers(args) if args.what == 'solvers' else horizons(args)


if __name__ == '__main__':
    main()
