"""DRMPC solve-time benchmark (seed 000): our CasADi NLP in a closed loop, and the same NLPs solved
by scipy's SLSQP (the closest thing to the seed's fmincon 'sqp') as the baseline, in one process.

    .venv/bin/python benchmarks/bench_drmpc.py [--horizon 80] [--ticks 400] [--baseline-ticks 20]
        [--solver ipopt] [--json out.json]

The loop: RK4 plant (10 substeps per delta) with d_v = 0.2 sin(t) + 0.1 sin(2t + 0.5), leader
v_r = 0.3, w_r = 0.1 from the origin, follower from (-0.6, -0.8, 0), DOB2 (poles -2..-3.5).
SLSQP gets exact gradients and Jacobians from CasADi (single shooting over the 2N inputs, same
cost, same diamond rows, same feasibility rows as active in that tick), started from the same
shifted plan; it is timed on `--baseline-ticks` of the recorded ticks spread over the run.
The seed reports fmincon at 0.34 s per solve on average.
"""
import argparse
import json
import sys
import time
from pathlib import Path

import casadi as ca
import numpy as np
import scipy.optimize

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from dob_control_ros.controllers.drmpc import DisturbanceRejectionMPC, DrmpcParams  # noqa: E402
from dob_control_ros.models import unicycle as uc  # noqa: E402
from dob_control_ros.observers.wmr_dob import make_wmr_observer  # noqa: E402


def closed_loop(mpc, ticks, delta=0.05, rho=0.2):
    obs = make_wmr_observer('dob2', delta)
    dist = lambda t: 0.2 * np.sin(t) + 0.1 * np.sin(2 * t + 0.5)  # noqa: E731
    xi, u_r = np.array([-0.6, -0.8, 0.0]), np.array([0.3, 0.1])
    obs.reset(xi)
    prev, rows = None, []
    for k in range(ticks):
        t = k * delta
        if prev is not None:
            obs.advance(prev[0], prev[1], delta)
        d_hat = obs.estimate(xi)
        p_rf, th = uc.tracking_error(uc.leader_closed_form(np.zeros(3), u_r, t), xi)
        res = mpc.solve(p_rf, th, u_r, d_hat)
        rows.append(dict(p_rf=p_rf, theta_rf=th, u_r=u_r, d_hat=d_hat, res=res))
        prev = (xi.copy(), res.command.copy())
        for j in range(10):
            xi = uc.rk4_step(uc.follower_rate, xi, delta / 10, res.command, dist(t + (j + 0.5) * delta / 10), rho)
    return rows


class SlsqpBaseline:
    """The same NLP, single shooting, for scipy.optimize.minimize(method='SLSQP')."""

    def __init__(self, p: DrmpcParams):
        N, dt = p.horizon_steps, p.sample_time
        U = ca.SX.sym('U', 2 * N)
        par = ca.SX.sym('par', 6)
        x = ca.vertcat(par[0], par[1], par[2])
        J, feas = 0, []
        for k in range(N):
            v, w = U[2 * k], U[2 * k + 1]
            urf = ca.vertcat(par[3] * ca.cos(x[2]) - v, par[3] * ca.sin(x[2]) - p.rho * w)
            J += ca.mtimes([x[:2].T, ca.DM(p.P), x[:2]]) + ca.mtimes([urf.T, ca.DM(p.Q), urf])
            x = ca.vertcat(x[0] + dt * (w * x[1] + urf[0]), x[1] + dt * (-w * x[0] + urf[1]), x[2] + dt * (par[4] - w))
            if k + 1 < N:
                feas.append((p.feasibility_r * N / (k + 1)) ** 2 - ca.sumsqr(x[:2]))
        J += p.terminal_weight * ca.sumsqr(x[:2])
        feas.append(p.feasibility_epsilon ** 2 - ca.sumsqr(x[:2]))
        dia = []
        for k in range(N):
            vt, wt = (U[2 * k] - par[5]) / p.a, U[2 * k + 1] / p.b
            dia += [1 - vt - wt, 1 - vt + wt, 1 + vt - wt, 1 + vt + wt]   # the four linear faces
        self.f = ca.Function('f', [U, par], [J, ca.gradient(J, U)])
        g_f, g_d = ca.vertcat(*feas), ca.vertcat(*dia)
        self.gf = ca.Function('gf', [U, par], [g_f, ca.jacobian(g_f, U)])
        self.gd = ca.Function('gd', [U, par], [g_d, ca.jacobian(g_d, U)])

    def solve(self, par, u0, feasibility_active):
        fun = lambda u: [np.asarray(a).ravel() for a in self.f(u, par)]  # noqa: E731
        cons = [{'type': 'ineq', 'fun': lambda u: np.asarray(self.gd(u, par)[0]).ravel(),
                 'jac': lambda u: np.asarray(self.gd(u, par)[1])}]
        if feasibility_active:
            cons.append({'type': 'ineq', 'fun': lambda u: np.asarray(self.gf(u, par)[0]).ravel(),
                         'jac': lambda u: np.asarray(self.gf(u, par)[1])})
        t0 = time.perf_counter()
        r = scipy.optimize.minimize(lambda u: fun(u)[0][0], u0, jac=lambda u: fun(u)[1], constraints=cons,
                                    method='SLSQP', options={'maxiter': 500, 'ftol': 1e-9})
        return time.perf_counter() - t0, float(r.fun), bool(r.success)


def stats(x):
    x = np.asarray(x) * 1e3
    return {'n': int(x.size), 'min_ms': float(x.min()), 'p50_ms': float(np.median(x)),
            'p90_ms': float(np.percentile(x, 90)), 'p99_ms': float(np.percentile(x, 99)),
            'max_ms': float(x.max()), 'mean_ms': float(x.mean())}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--horizon', type=int, default=80)
    ap.add_argument('--ticks', type=int, default=400)
    ap.add_argument('--baseline-ticks', type=int, default=20)
    ap.add_argument('--solver', default='ipopt')
    ap.add_argument('--json')
    a = ap.parse_args(argv)
    params = DrmpcParams(horizon_steps=a.horizon, solver=a.solver, time_budget_fraction=0.4)
    mpc = DisturbanceRejectionMPC(params)
    rows = closed_loop(mpc, a.ticks)
    ours = [r['res'].solve_time_s for r in rows]
    fallbacks = {}
    for r in rows:
        fallbacks[r['res'].fallback] = fallbacks.get(r['res'].fallback, 0) + 1
    active = float(np.mean([r['res'].feasibility_active for r in rows]))

    base = SlsqpBaseline(params)
    idx = np.linspace(1, len(rows) - 1, min(a.baseline_ticks, len(rows) - 1)).astype(int)
    b_times, cost_gap, b_ok = [], [], 0
    for i in idx:
        r, prev = rows[i], rows[i - 1]['res']
        par = np.r_[r['p_rf'], r['theta_rf'], r['u_r'], r['d_hat']]
        plan = prev.u_tilde_plan if prev.u_tilde_plan is not None else np.tile(r['u_r'], (a.horizon, 1))
        u0 = np.r_[plan[1:], plan[-1:]].ravel()          # the same shifted warm start
        active_here = rows[i - 1]['res'].feasibility_active
        t, cost, ok = base.solve(par, u0, active_here)
        b_times.append(t)
        b_ok += ok
        if r['res'].fallback == 'none':
            cost_gap.append(abs(cost - r['res'].cost) / max(1e-9, abs(r['res'].cost)))
    so, sb = stats(ours), stats(b_times)
    out = {'horizon': a.horizon, 'solver': a.solver, 'ours': so, 'slsqp': sb,
           'ratio_p50_slsqp_over_ours': sb['p50_ms'] / so['p50_ms'], 'fallbacks': fallbacks,
           'feasibility_active_fraction': active, 'slsqp_success': f'{b_ok}/{len(idx)}',
           'max_relative_cost_gap': float(max(cost_gap)) if cost_gap else None,
           'seed_fmincon_mean_ms': 340.0}
    print(f'DRMPC N={a.horizon}, delta=0.05 s, {a.ticks} closed-loop ticks, solver {a.solver}')
    for name, s in (('ours (CasADi ' + a.solver + ')', so), ('SLSQP baseline (scipy)', sb)):
        print(f"  {name:<28} n={s['n']:4d}  min {s['min_ms']:7.2f}  p50 {s['p50_ms']:7.2f}  p90 {s['p90_ms']:7.2f}"
              f"  p99 {s['p99_ms']:7.2f}  max {s['max_ms']:7.2f}  mean {s['mean_ms']:7.2f} ms")
    print(f"  ratio of medians SLSQP / ours: {out['ratio_p50_slsqp_over_ours']:.1f}x;"
          f"  seed's fmincon: mean 340 ms")
    print(f"  targets: p50 <= 5 ms -> {'met' if so['p50_ms'] <= 5 else 'MISSED'};"
          f"  p99 < delta = 50 ms -> {'met' if so['p99_ms'] < 50 else 'MISSED'}")
    print(f"  fallbacks {fallbacks}; feasibility active {100 * active:.0f} % of ticks;"
          f" SLSQP success {out['slsqp_success']}; max relative cost gap {out['max_relative_cost_gap']}")
    if a.json:
        Path(a.json).write_text(json.dumps(out, indent=2))
    return 0


if __name__ == '__main__':
    sys.exit(main())
