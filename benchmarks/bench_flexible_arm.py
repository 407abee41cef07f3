#!/usr/bin/env python3
"""Flexible-arm benchmarks and sweeps (seed 004), in process, no ROS: the nodes' own loop objects in the nodes'
lockstep order (schema.closed_loop, which reproduces a node run: test_flexible_arm_scenarios.py).

    .venv/bin/python benchmarks/bench_flexible_arm.py solvers    [--repeat 3]
    .venv/bin/python benchmarks/bench_flexible_arm.py observers  [--seconds 10]
    .venv/bin/python benchmarks/bench_flexible_arm.py horizons

solvers: every MPC solve and target selection of the load scenario (flexarm_load_output_mpc, 501 ticks) timed,
at N = 20 (ours, 0.02 s) and N = 11 (the seed's, 0.1 s); the same condensed MPC QPs re-solved by OSQP (ratio
OSQP / ProxSuite on the same problems, in the same process). Prints p50 / p99 / max.

observers: the seed's Fig. 11 trade-off: the load scenario at 80 and 60 dB with the Kalman observer and with
poles placed at radii 0.3 .. 0.95; per design the settling step, the load estimate's convergence time, the
ringing (std after 3 s), the steady offset and the MPC fallbacks.

horizons: the shortest horizon for which the step is feasible from its start (an LP), at 0.02 s and 0.1 s, with
the seed's bounds and with the hardware's torque bounds.
"""
import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))

from dob_control_ros.evaluation.params import flat_params  # noqa: E402
from dob_control_ros.runner.scenario import load_scenario  # noqa: E402
from dob_control_ros.systems.flexible_arm.checks import settling  # noqa: E402
from dob_control_ros.systems.flexible_arm.schema import (CONTROLLER_PARAMS, PLANT_PARAMS, closed_loop,  # noqa: E402
                                                         constraints_from_params, make_controller_loop,
                                                         make_observer_loop, make_plant_loop, model_matrices)


def scenario(name, plant=None, ctrl=None):
    params = load_scenario(name)
    pp = flat_params(params, 'flexible_arm_plant', PLANT_PARAMS)
    cp = flat_params(params, 'flexible_arm_controller', CONTROLLER_PARAMS)
    pp.update(plant or {})
    cp.update(ctrl or {})
    return pp, cp


def pct(a):
    a = 1e3 * np.asarray(a)
    return f'{np.median(a):.3f} / {np.percentile(a, 99):.3f} / {np.max(a):.3f}'


def solvers(repeat):
    import osqp
    import scipy.sparse as sp
    from dob_control_ros.systems.flexible_arm.loops import Measurement
    print('| case | MPC solve p50 / p99 / max [ms] | target selection p50 / p99 / max [ms] | OSQP / ProxSuite (median) |')
    print('|---|---|---|---|')
    for label, plant, ctrl in (('N = 20 at 0.02 s (ours)', {}, {}),
                               ('N = 11 at 0.1 s (the seed)', {'control_period': 0.1},
                                {'control_period': 0.1, 'mpc.horizon': 11})):
        pp, cp = scenario('flexarm_load_output_mpc', plant, ctrl)
        solve, target, problems = [], [], []
        for _ in range(repeat):
            plant_loop, ctrl_loop, obs = make_plant_loop(pp), make_controller_loop(cp), make_observer_loop(cp)
            mpc = ctrl_loop.mpc
            for _ in range(int(round(pp['sim_duration_s'] / pp['control_period'])) + 1):
                smp = plant_loop.sample()
                z = obs.step(Measurement(smp.stamp_ns, smp.y, smp.u_applied)).z
                r = ctrl_loop.tick(z)
                solve.append(r.solve_time_s)
                target.append(r.target_time_s)
                x_dev = z[:8] - r.x_r
                problems.append((mpc.Su.T @ mpc.Qbar @ (mpc.Sx @ x_dev), mpc.upper(x_dev, r.x_r, r.u_r)))
                plant_loop.advance(r.command)
        P = sp.csc_matrix(mpc.Hq)
        A = sp.csc_matrix(mpc.Cq)
        solver = osqp.OSQP()
        solver.setup(P, problems[0][0], A, np.full(A.shape[0], -np.inf), problems[0][1], verbose=False,
                     eps_abs=1e-7, eps_rel=1e-7, polish=True, max_iter=20000)
        t_osqp = []
        for q, u in problems:
            solver.update(q=q, u=u)
            t0 = time.perf_counter()
            solver.solve()
            t_osqp.append(time.perf_counter() - t0)
        ratio = np.median(t_osqp) / np.median(solve)
        print(f'| {label}: {mpc.Cq.shape[0]} rows, {mpc.Hq.shape[0]} variables | {pct(solve)} | {pct(target)} | '
              f'{ratio:.2f} |')


def observers(seconds):
    print('| SNR | observer | settling [steps] | d conv. [s] | ringing std [rad] | steady offset [rad] | fallbacks |')
    print('|---|---|---|---|---|---|---|')
    for snr in (80.0, 60.0):
        for design in ('kalman', 0.95, 0.9, 0.8, 0.7, 0.5, 0.3):
            ctrl = {'observer.gain': 'kalman'} if design == 'kalman' else {'observer.gain': 'poles',
                                                                          'observer.pole_radius': design}
            pp, cp = scenario('flexarm_load_output_mpc', {'noise.snr_db': snr, 'sim_duration_s': seconds}, ctrl)
            sim = closed_loop(pp, cp, seconds)
            dt = pp['control_period']
            t = np.arange(len(sim['x'])) * dt
            y = sim['x'][:, [2, 6]]
            y_r = np.asarray(cp['reference.joint_angles'])
            k_s, _ = settling(y, y[0], y_r, 0.01)
            load = make_plant_loop(pp).load
            err = np.max(np.abs(sim['z'][:, 8:] - load), axis=1)
            bad = np.flatnonzero(err > 0.1 * np.max(np.abs(load)))
            conv = (bad[-1] + 1) * dt if bad.size else 0.0
            after = t >= 3.0
            ring = float(np.max(np.std(y[after] - y[after].mean(axis=0), axis=0)))
            off = float(np.max(np.abs(np.mean(y[t >= t[-1] - 1.0] - y_r, axis=0))))
            fb = sum(v for k, v in sim['fallbacks'].items() if k != 'none')
            name = 'Kalman' if design == 'kalman' else f'poles at {design}'
            print(f'| {snr:g} dB | {name} | {k_s if k_s is not None else "-"} | '
                  f'{conv:.2f}{"" if conv < t[-1] else " (not)"} | {ring:.3g} | {off:.3g} | {fb} |')


def horizons():
    from dob_control_ros.controllers.flexible_arm_mpc import TargetSelector, shortest_feasible_horizon
    from dob_control_ros.models.flexible_arm import OUTPUT_MATRIX
    print('| sample time | torque bound [N m] | shortest feasible N | preview [s] |')
    print('|---|---|---|---|')
    for dt in (0.02, 0.1):
        for tmax in ([100.0, 100.0], [1.39, 0.24]):
            _, cp = scenario('flexarm_step_state_mpc', None, {'control_period': dt, 'constraints.torque_max': tmax})
            A, B, BL = model_matrices(cp)
            c = constraints_from_params(cp)
            x_r, u_r, _, _, _ = TargetSelector(A, B, OUTPUT_MATRIX, BL, c).solve(np.asarray(cp['reference.joint_angles']),
                                                                                 np.zeros(2))
            n = shortest_feasible_horizon(A, B, np.diag(cp['mpc.q']), np.diag(cp['mpc.r']), c, np.zeros(8), x_r, u_r,
                                          max_horizon=200)
            print(f'| {dt:g} s | {tmax} | {n} | {n * dt:.2f} |')


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest='what', required=True)
    s = sub.add_parser('solvers')
    s.add_argument('--repeat', type=int, default=3)
    o = sub.add_parser('observers')
    o.add_argument('--seconds', type=float, default=10.0)
    sub.add_parser('horizons')
    a = ap.parse_args()
    if a.what == 'solvers':
        solvers(a.repeat)
    elif a.what == 'observers':
        observers(a.seconds)
    else:
        horizons()


if __name__ == '__main__':
    main()
