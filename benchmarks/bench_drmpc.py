#!/usr/bin/env python3
"""Closed-loop solve-time benchmark of the DRMPC (seed 000) against a SciPy SLSQP baseline.

    .venv/bin/python benchmarks/bench_drmpc.py [--ticks 400] [--baseline-ticks 30] [--horizon 80]
                                               [--solver NAME] [--reference NAME] [--json out.json]

1. Closed loop, in process: plant = RK4 of the head-point kinematics (models/unicycle.py), 10
   substeps per delta, disturbance d_v = 0.2 sin t + 0.1 sin(2t + 0.5) (held per substep at its
   midpoint); leader = closed-form circle from (0, 0, 0) with v_r = 0.3, w_r = 0.1; follower from
   (-0.6, -0.8, 0); DOB2 = HarmonicDisturbanceObserver([1, 2], delta, poles [-2, -2.5, -3, -3.5]),
   used per tick as advance(prev_xi, prev_cmd, delta) then estimate(xi). Every solve() is timed
   (its own wall time, fallbacks included), every NLP input (p_rf, theta_rf, u_r, d_hat, whether
   the feasibility rows were on) is recorded.
2. Baseline: the SAME NLPs, for --baseline-ticks recorded inputs spread evenly over the run,
   solved by scipy.optimize.minimize(method='SLSQP') -- the nearest thing here to the seed's
   fmincon 'sqp'. Like the seed's MATLAB code it optimises the input sequence only (single
   shooting), starts from the leader input [v_r, w_r] repeated, and gets EXACT gradients and
   constraint Jacobians from CasADi (generated once), not finite differences. The same ticks are
   also solved by our controller from a cold start, for an apples-to-apples figure.
3. With --reference NAME (e.g. --solver rti_hpipm+ipopt --reference sqp_qrqp+ipopt): the same closed loop run
   again in the same process with the reference solver, its solve times and ratios beside ours, and the tracking
   of both (RMS |p_rf|, the closed loop's summed stage cost p' P p + u_rf' Q u_rf); on the baseline ticks, the
   cost of our executed plan (rolled out through the model) against the converged optimum at the same state.
"""
import argparse
import json
import math
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))

import casadi as ca  # noqa: E402
from scipy.optimize import minimize  # noqa: E402

from dob_control_ros.controllers.drmpc import (FALLBACKS, DisturbanceRejectionMPC,  # noqa: E402
                                               DrmpcParams)
from dob_control_ros.models.unicycle import (follower_rate, input_error, leader_closed_form,  # noqa: E402
                                             rk4_step, tracking_error)
from dob_control_ros.observers.wmr_dob import HarmonicDisturbanceObserver  # noqa: E402

SEED_FMINCON_MEAN_S = 0.34   # seed 000, "Extension 1": average fmincon solve time at N = 80
COST_RTOL = 1e-4             # SLSQP and our optimum must agree to this relative cost difference


def disturbance(t):
    return 0.2 * math.sin(t) + 0.1 * math.sin(2.0 * t + 0.5)


def closed_loop(mpc, ticks, u_r=(0.3, 0.1), xi0=(-0.6, -0.8, 0.0), substeps=10):
    prm = mpc.params
    dt, rho = prm.sample_time, prm.rho
    u_r = np.asarray(u_r, dtype=float)
    xi = np.asarray(xi0, dtype=float)
    obs = HarmonicDisturbanceObserver([1.0, 2.0], dt, poles=[-2.0, -2.5, -3.0, -3.5])
    obs.reset(xi)
    prev = None
    rec = []
    for k in range(ticks):
        t = k * dt
        if prev is not None:
            obs.advance(prev[0], prev[1], dt)
        d_hat = obs.estimate(xi)
        p_rf, th_rf = tracking_error(leader_closed_form(np.zeros(3), u_r, t), xi)
        active_before = mpc.feasibility_active
        res = mpc.solve(p_rf, th_rf, u_r, d_hat)
        rec.append(dict(p_rf=p_rf, theta_rf=th_rf, d_hat=d_hat, d_true=disturbance(t),
                        feas_on=bool(active_before and prm.feasibility_enabled), res=res))
        prev = (xi.copy(), res.command.copy())
        h = dt / substeps
        for j in range(substeps):
            xi = rk4_step(follower_rate, xi, h, res.command, disturbance(t + (j + 0.5) * h), rho)
    return rec, u_r


class SlsqpBaseline:
    """The MPC NLP in single shooting for scipy SLSQP, with CasADi-generated exact derivatives."""

    def __init__(self, prm, r, eps):
        N, dt, rho, a, b = prm.horizon_steps, prm.sample_time, prm.rho, prm.a, prm.b
        Pm, Qm = ca.DM(np.asarray(prm.P, float)), ca.DM(np.asarray(prm.Q, float))
        U = ca.SX.sym('U', 2 * N)     # [v_0, w_0, v_1, w_1, ...]
        par = ca.SX.sym('par', 6)
        px, py, th = par[0], par[1], par[2]
        vr, wr, d = par[3], par[4], par[5]
        J, lin, feas = 0, [], []
        for k in range(N):
            v, w = U[2 * k], U[2 * k + 1]
            p = ca.vertcat(px, py)
            urf = ca.vertcat(vr * ca.cos(th) - v, vr * ca.sin(th) - rho * w)
            J += ca.mtimes([p.T, Pm, p]) + ca.mtimes([urf.T, Qm, urf])
            if k >= 1:
                feas.append((r * N / k) ** 2 - (px ** 2 + py ** 2))
            vt, wt = (v - d) / a, w / b
            lin += [1 - (vt + wt), 1 - (vt - wt), 1 + (vt + wt), 1 + (vt - wt)]   # >= 0
            px, py, th = (px + dt * (w * py + urf[0]), py + dt * (-w * px + urf[1]),
                          th + dt * (wr - w))
        J += prm.terminal_weight * (px ** 2 + py ** 2)
        feas.append(eps ** 2 - (px ** 2 + py ** 2))
        g_lin, g_feas = ca.vertcat(*lin), ca.vertcat(*feas)
        self.N = N
        self.f = ca.Function('f', [U, par], [J, ca.gradient(J, U)]).expand()
        self.glin = ca.Function('gl', [U, par], [g_lin, ca.jacobian(g_lin, U)]).expand()
        self.gfeas = ca.Function('gf', [U, par], [g_feas, ca.jacobian(g_feas, U)]).expand()

    def solve(self, p_rf, theta_rf, u_r, d_hat, feas_on, maxiter=1000):
        par = np.array([p_rf[0], p_rf[1], theta_rf, u_r[0], u_r[1], d_hat])

        def fun(u):
            f, gr = self.f(u, par)
            return float(f), np.asarray(gr, float).ravel()

        cons = [{'type': 'ineq', 'fun': lambda u: np.asarray(self.glin(u, par)[0], float).ravel(),
                 'jac': lambda u: np.asarray(self.glin(u, par)[1], float)}]
        if feas_on:
            cons.append({'type': 'ineq',
                         'fun': lambda u: np.asarray(self.gfeas(u, par)[0], float).ravel(),
                         'jac': lambda u: np.asarray(self.gfeas(u, par)[1], float)})
        u0 = np.tile([u_r[0], u_r[1]], self.N)    # the seed's u_f0 = [v_r, w_r]
        t0 = time.perf_counter()
        sol = minimize(fun, u0, jac=True, method='SLSQP', constraints=cons,
                       options={'maxiter': maxiter, 'ftol': 1e-10})
        el = time.perf_counter() - t0
        viol = 0.0
        for c in cons:
            viol = max(viol, float(np.max(-c['fun'](sol.x))))
        return dict(time=el, cost=float(sol.fun), success=bool(sol.success), nit=int(sol.nit),
                    message=str(sol.message), viol=viol, u0=sol.x[0:2].copy())


def dist(x_s):
    x = np.asarray(x_s, float) * 1e3
    return dict(min=float(x.min()), p50=float(np.percentile(x, 50)),
                p90=float(np.percentile(x, 90)), p99=float(np.percentile(x, 99)),
                max=float(x.max()), mean=float(x.mean()), n=int(x.size))


def fmt(name, d):
    return (f'{name:<26s} n={d["n"]:4d}  min {d["min"]:8.3f}  p50 {d["p50"]:8.3f}  '
            f'p90 {d["p90"]:8.3f}  p99 {d["p99"]:8.3f}  max {d["max"]:8.3f}  '
            f'mean {d["mean"]:8.3f}  [ms]')


def realised_cost(rec, prm, u_r):
    """Sum over the closed loop's ticks of p_rf' P p_rf + u_rf' Q u_rf at the executed model input u~_f(0)."""
    P, Q = np.asarray(prm.P, float), np.asarray(prm.Q, float)
    total = 0.0
    for r in rec:
        p = np.asarray(r['p_rf'], float)
        urf = input_error(float(r['theta_rf']), u_r, r['res'].u_tilde0, prm.rho)
        total += float(p @ P @ p + urf @ Q @ urf)
    return total


def plan_cost(mpc, r, u_r):
    """The NLP objective of a tick's executed plan rolled out through the model (gap-free, unlike an RTI's iterate)."""
    plan = r['res'].u_tilde_plan
    xs = mpc.rollout(r['p_rf'], r['theta_rf'], u_r, plan)
    par = np.array([r['p_rf'][0], r['p_rf'][1], r['theta_rf'], u_r[0], u_r[1], r['d_hat']])
    return float(mpc._eval(mpc._pack(xs, plan), par)[0])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--ticks', type=int, default=400)
    ap.add_argument('--baseline-ticks', type=int, default=30)
    ap.add_argument('--horizon', type=int, default=80)
    ap.add_argument('--solver', default=None, help='DrmpcParams.solver (default: its default)')
    ap.add_argument('--reference', default=None,
                    help='also run the closed loop with this solver, in the same process, and compare')
    ap.add_argument('--json', default=None, help='write the figures to this file')
    args = ap.parse_args(argv)

    kw = {'horizon_steps': args.horizon}
    if args.solver:
        kw['solver'] = args.solver
    prm = DrmpcParams(**kw)
    t0 = time.perf_counter()
    mpc = DisturbanceRejectionMPC(prm)
    build_s = time.perf_counter() - t0
    rec, u_r = closed_loop(mpc, args.ticks)
    times = [r['res'].solve_time_s for r in rec]
    fb = {k: sum(r['res'].fallback == k for r in rec) for k in FALLBACKS}
    err = np.array([np.linalg.norm(r['p_rf']) for r in rec])
    half = len(err) // 2
    first_active = next((i for i, r in enumerate(rec) if r['res'].feasibility_active), None)
    ours = dist(times)
    ours_iter = [r['res'].iterations for r in rec]

    # Baseline on evenly spread recorded ticks (tick 0, the cold transient, included).
    nb = max(0, min(args.baseline_ticks, len(rec)))
    idx = sorted(set(np.linspace(0, len(rec) - 1, nb).round().astype(int).tolist())) if nb else []
    base = SlsqpBaseline(prm, prm.feasibility_r, prm.feasibility_epsilon)
    cold = DisturbanceRejectionMPC(prm)
    sl_t, cold_t, dcost, rows = [], [], [], []
    for i in idx:
        r = rec[i]
        b = base.solve(r['p_rf'], r['theta_rf'], u_r, r['d_hat'], r['feas_on'])
        cold.reset()
        cold.feasibility_active = r['feas_on']
        rc = cold.solve(r['p_rf'], r['theta_rf'], u_r, r['d_hat'])
        ours_cost = r['res'].cost if r['res'].fallback == 'none' else float('nan')
        sl_t.append(b['time'])
        cold_t.append(rc.solve_time_s)
        rel = (b['cost'] - ours_cost) / max(1.0, abs(ours_cost))
        dcost.append(rel)
        rows.append(dict(tick=i, feas_on=r['feas_on'], ours_cost=ours_cost,
                         ours_cold_cost=rc.cost, slsqp_cost=b['cost'], rel_diff=rel,
                         slsqp_success=b['success'], slsqp_nit=b['nit'], slsqp_viol=b['viol'],
                         slsqp_message=b['message'], du0=float(np.max(np.abs(
                             b['u0'] - r['res'].u_tilde0)))))
    sl = dist(sl_t) if sl_t else None
    cd = dist(cold_t) if cold_t else None
    # Our executed plans against the converged optimum (the cold solve above, IPOPT to tol) at the same states.
    subopt = []
    for row in rows:
        r = rec[row['tick']]
        if r['res'].fallback == 'none' and math.isfinite(row['ours_cold_cost']):
            c = plan_cost(mpc, r, u_r)
            subopt.append((c - row['ours_cold_cost']) / max(1.0, abs(row['ours_cold_cost'])))
    cost = realised_cost(rec, prm, u_r)
    ref = None
    if args.reference:
        ref_prm = DrmpcParams(**dict(kw, solver=args.reference))
        ref_mpc = DisturbanceRejectionMPC(ref_prm)
        ref_rec, _ = closed_loop(ref_mpc, args.ticks)
        ref_err = np.array([np.linalg.norm(r['p_rf']) for r in ref_rec])
        ref = dict(solver=args.reference, times=dist([r['res'].solve_time_s for r in ref_rec]),
                   rms_last_half=float(np.sqrt(np.mean(ref_err[half:] ** 2))),
                   cost=realised_cost(ref_rec, ref_prm, u_r),
                   fallbacks={k: sum(r['res'].fallback == k for r in ref_rec) for k in FALLBACKS})

    print(f'DRMPC closed loop: N = {prm.horizon_steps}, delta = {prm.sample_time} s, '
          f'solver = {prm.solver}, ticks = {len(rec)}, build {build_s:.2f} s')
    print(f'  r = {prm.feasibility_r:.4f} m, epsilon = {prm.feasibility_epsilon:.4f} m, '
          f'time budget {prm.time_budget_s * 1e3:.1f} ms per attempt')
    print(fmt('ours (closed loop, warm)', ours))
    print(f'  iterations per tick: median {np.median(ours_iter):.0f}, max {max(ours_iter)}; '
          f'robust-solver retries {mpc.counters["retries"]}')
    if cd:
        print(fmt('ours (same ticks, cold)', cd))
    if sl:
        print(fmt('SLSQP (same ticks, cold)', sl))
        ok = [r for r in rows if r['slsqp_success'] and math.isfinite(r['rel_diff'])]
        print(f'  SLSQP: exact CasADi gradients/Jacobians, single shooting, start [v_r, w_r]; '
              f'success {sum(r["slsqp_success"] for r in rows)}/{len(rows)}, '
              f'max constraint violation {max(r["slsqp_viol"] for r in rows):.2e}')
        print(f'  ratio of medians SLSQP / ours(warm) = {sl["p50"] / ours["p50"]:.1f}x, '
              f'SLSQP / ours(cold) = {sl["p50"] / cd["p50"]:.1f}x')
        if ok:
            rd = np.array([r['rel_diff'] for r in ok])
            print(f'  cost difference (SLSQP - ours) / max(1, |ours|): max |.| = '
                  f'{np.max(np.abs(rd)):.2e}, mean {np.mean(rd):.2e} over {len(ok)} ticks; '
                  f'max |u0 difference| = {max(r["du0"] for r in ok):.2e}; agree within '
                  f'{COST_RTOL:g}: {bool(np.max(np.abs(rd)) <= COST_RTOL)}')
    if subopt:
        print(f'  our executed plan (rolled out) vs the converged optimum at the same state, (ours - opt) / '
              f'max(1, |opt|): max {max(subopt):.2e}, median {np.median(subopt):.2e} over {len(subopt)} ticks')
    if ref:
        print(fmt(f'reference {ref["solver"]}', ref['times']))
        print(f'  ours / reference: median {ours["p50"] / ref["times"]["p50"]:.2f}x, '
              f'p99 {ours["p99"] / ref["times"]["p99"]:.2f}x (same process, same closed loop)')
        print(f'  tracking, ours vs reference: |p_rf| RMS over last half {np.sqrt(np.mean(err[half:] ** 2)):.3e} '
              f'vs {ref["rms_last_half"]:.3e} m; summed stage cost {cost:.6g} vs '
              f'{ref["cost"]:.6g}; reference fallbacks {ref["fallbacks"]}')
    n_act = sum(r['res'].feasibility_active for r in rec)
    print(f'  feasibility rows active on {n_act}/{len(rec)} ticks (first at tick {first_active})')
    print(f'  fallbacks: {fb}, projected: {mpc.counters["projected"]}')
    for i in np.argsort(times)[::-1][:3]:
        res = rec[i]['res']
        print(f'  slow tick {i:4d}: {res.solve_time_s * 1e3:7.2f} ms, fallback {res.fallback}, '
              f'{res.iterations} it, {res.status[:110]}')
    print(f'  tracking: |p_rf| RMS over last half = {np.sqrt(np.mean(err[half:] ** 2)):.2e} m, '
          f'final {err[-1]:.2e} m')
    print(f'  median within 5 ms: {ours["p50"] <= 5.0}; p99 below delta '
          f'({prm.sample_time * 1e3:.0f} ms): {ours["p99"] < prm.sample_time * 1e3}')
    line = f'  seed reference: fmincon (MATLAB, sqp) mean {SEED_FMINCON_MEAN_S:.2f} s at N = 80'
    if prm.horizon_steps == 80:
        line += (f'; ours mean {ours["mean"]:.3f} ms -> '
                 f'{SEED_FMINCON_MEAN_S * 1e3 / ours["mean"]:.0f}x faster (different machine '
                 'and language: indicative only)')
    print(line)

    if args.json:
        out = dict(horizon=prm.horizon_steps, solver=prm.solver, ticks=len(rec),
                   sample_time=prm.sample_time, r=prm.feasibility_r,
                   epsilon=prm.feasibility_epsilon,
                   ours=ours, ours_cold=cd, slsqp=sl,
                   ratio_medians_slsqp_over_ours=(sl['p50'] / ours['p50']) if sl else None,
                   feasibility_active_fraction=float(np.mean([r['res'].feasibility_active
                                                              for r in rec])),
                   first_active_tick=first_active, fallbacks=fb,
                   projected=mpc.counters['projected'], retries=mpc.counters['retries'],
                   rms_last_half=float(np.sqrt(np.mean(err[half:] ** 2))),
                   seed_fmincon_mean_s=SEED_FMINCON_MEAN_S, baseline=rows,
                   plan_suboptimality=subopt, cost=cost, reference=ref,
                   slsqp_gradients='exact (CasADi)')
        with open(args.json, 'w') as f:
            json.dump(out, f, indent=1)
        print(f'  wrote {args.json}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
