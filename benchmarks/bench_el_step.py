#!/usr/bin/env python3
"""Per-tick compute time of the Euler-Lagrange controllers (CTC + disturbance observer, 4-channel
teleoperation side), in one process, timed with time.perf_counter. Prints figures, asserts nothing.

    .venv/bin/python benchmarks/bench_el_step.py [--iters 20000] [--warmup 1000] [--rounds 4]

What one timed step is (the compute of nodes/ctc_controller.py tick(), message handling excluded):
    observer.advance(q[k-1], qd[k-1], tau[k-1], dt=1e-3, q[k], qd[k]); tau_hat = observer.estimate(qd[k])
    q_r, q_r', q_r'' = SinusoidReference(t_k); tau = ComputedTorqueController.torque(q, qd, q_r, ..., tau_hat)

1. PHANToM Omni, nominal PhantomOmniModel() (Table S1), NDOB with alpha = alpha_d nu_2 = 100 * 0.008,
   bound 0.5 N m, CTC K_p = 1.4, K_d = 0.5 (torque form), torque limit 1 N m, the reference of
   config/el_phantom_base.yaml. The state is NOT synthetic-constant: between the timed steps (outside
   the timer) a "true" PHANToM (the plant's alpha of el_phantom_base.yaml, 0.15 kg payload, a small
   sinusoidal disturbance) is integrated by RK4 over 1 ms with the torque just computed, so every tick
   sees a new, dynamically consistent (q, qd, tau) and the estimate stays in its physical range.
2. The same closed loop with the observers none, ldob, velocity_ldob (as observer_from_params builds them).
3. The teleoperation master side (controllers/teleop.py FourChannelSide), seed gains and nominal
   model of config/teleop_base.yaml, 4 ms period, on a smooth master/slave trajectory whose measured
   joint torque is the inverse dynamics of the true master (so the NDOB stays bounded). Timed twice:
   observe() + control() alone, and the node's whole compute (cartesian_state, J^-T tau, observe, control).
4. Baselines: (a) the NDOB step with a naive zero-order-hold observer (L = X^-1 M^-1 by inv, Phi =
   scipy.linalg.expm(-L dt), z+ = Phi z + (I - Phi)(N - tau - p)), same loop otherwise; (b) a 6-joint
   serial arm (inline URDF) through PinocchioModel: EulerLagrangeNDOB.advance + estimate +
   ComputedTorqueController.torque, closed loop with a pinocchio plant (RK4, aba).
Every case runs --rounds blocks, round robin over the cases with a rotating order (each block a fresh
closed loop after --warmup untimed steps), so that load from other processes is spread evenly; the
blocks are pooled. Each step is also timed with time.thread_time (reported beside the wall figures) to tell the step's own
CPU work from descheduling by other processes. Ends with one JSON line holding every number.
"""
import argparse
import gc
import json
import math
import os
import platform
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))

import scipy  # noqa: E402
from scipy.linalg import expm  # noqa: E402

from dob_control_ros.controllers.ctc import ComputedTorqueController  # noqa: E402
from dob_control_ros.controllers.teleop import FourChannelSide  # noqa: E402
from dob_control_ros.systems.euler_lagrange.schema import SinusoidReference, nu2_bound  # noqa: E402
from dob_control_ros.models.el import PhantomOmniModel, TwoLinkPlanarArm  # noqa: E402
from dob_control_ros.observers.el_dob import EulerLagrangeNDOB, make_el_observer  # noqa: E402

DT = 1e-3                       # PHANToM control period (config: control_period 0.001)
TELEOP_DT = 0.004               # teleop control period (config/teleop_base.yaml)
ALPHA_D, NU2 = 100.0, 0.008     # el_phantom_base.yaml: alpha_d; nu_2 "0.0080 for this reference"
PHANTOM_TRUE_ALPHA = (0.00683, -0.003234, -0.003432, 0.002594, 0.00217, 0.001736, 0.164, -0.01054)
PAYLOAD_KG = 0.15
REF = dict(offsets=[0.0, 0.8], amplitudes=[0.4, 0.3], frequencies=[2.5132741228718345] * 2,
           phases=[1.5707963267948966] * 2)


# --------------------------------------------------------------------------- helpers
def stats_us(x_s):
    x = np.asarray(x_s, float) * 1e6
    return dict(n=int(x.size), median_us=float(np.median(x)), p90_us=float(np.percentile(x, 90)),
                p99_us=float(np.percentile(x, 99)), max_us=float(x.max()), mean_us=float(x.mean()))


def rk4(f, q, qd, h):
    k1q, k1v = qd, f(q, qd)
    k2q, k2v = qd + 0.5 * h * k1v, f(q + 0.5 * h * k1q, qd + 0.5 * h * k1v)
    k3q, k3v = qd + 0.5 * h * k2v, f(q + 0.5 * h * k2q, qd + 0.5 * h * k2v)
    k4q, k4v = qd + h * k3v, f(q + h * k3q, qd + h * k3v)
    return (q + h / 6 * (k1q + 2 * k2q + 2 * k3q + k4q),
            qd + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v))


def timer_overhead(n=20000):
    pc = time.perf_counter
    out = np.empty(n)
    for i in range(n):
        t0 = pc()
        t1 = pc()
        out[i] = t1 - t0
    return float(np.median(out)) * 1e6


class NaiveZohNDOB:
    """Timing baseline only: the EL NDOB (30)-(33) discretised the 'obvious' way, a zero-order hold
    of z' = -L z + L (N - tau - p) over dt with L = X^-1 M^-1(q) recomputed (inv) and
    Phi = expm(-L dt) every tick. Biased (el_dob.py docstring): it weights the z step by I - Phi but
    the p step by dt L, so the estimate over-weights M q'' by dt L (I - Phi)^-1."""

    name = 'ndob_naive_zoh_expm'

    def __init__(self, model, alpha, bound=math.inf):
        self.model, self.dof = model, model.dof
        self.X = np.eye(model.dof) / float(alpha)
        self.P = np.linalg.inv(self.X)
        self.bound = np.broadcast_to(np.asarray(bound, float), (self.dof,)).copy()
        self.eye = np.eye(self.dof)
        self.z = np.zeros(self.dof)
        self.saturated = False
        self.initialized = False

    def reset(self, q, qd, estimate=None):
        self.z = -self.P @ np.asarray(qd, float)
        self.initialized = True

    def gain(self, q):
        return self.P @ np.linalg.inv(self.model.mass_matrix(q))

    def advance(self, q, qd, tau, dt, q_next=None, qd_next=None):
        phi = expm(-dt * self.gain(q))
        u = self.model.nonlinear_effects(q, qd) - tau - self.P @ qd
        self.z = phi @ self.z + (self.eye - phi) @ u

    def estimate(self, qd):
        raw = self.z + self.P @ qd
        out = np.clip(raw, -self.bound, self.bound)
        self.saturated = bool(np.any(out != raw))
        if self.saturated:
            self.z = out - self.P @ qd
        return out


# --------------------------------------------------------------------------- EL closed loop
def el_closed_loop(ctrl_model, observer, ctc, ref, accel, q0, qd0, iters, warmup,
                   dt=DT, plant_substeps=1):
    """Closed loop controller <-> plant; only the controller step is inside the timer.
    accel(q, qd, tau, t) -> q'' of the true plant."""
    q, qd = np.array(q0, float), np.array(qd0, float)
    observer.reset(q, qd)
    tau = np.zeros(ctrl_model.dof)
    times, cpu = np.empty(iters), np.empty(iters)
    pc, tc = time.perf_counter, time.thread_time
    sat = clamped = 0
    err = []
    h = dt / plant_substeps
    for k in range(1, warmup + iters + 1):
        # plant over [t_{k-1}, t_k] with the torque computed at t_{k-1} (measured effort = that torque)
        qp, qdp = q, qd
        t_prev = (k - 1) * dt
        for j in range(plant_substeps):
            tj = t_prev + (j + 0.5) * h
            q, qd = rk4(lambda a, b: accel(a, b, tau, tj), q, qd, h)
        tk = k * dt
        c0 = tc()
        t0 = pc()
        observer.advance(qp, qdp, tau, dt, q, qd)
        tau_hat = observer.estimate(qd)
        qr, qdr, qddr = ref(tk)
        tau, _, cl = ctc.torque(q, qd, qr, qdr, qddr, tau_hat)
        s = observer.saturated
        t1 = pc()
        c1 = tc()
        if k > warmup:
            times[k - warmup - 1] = t1 - t0
            cpu[k - warmup - 1] = c1 - c0
            sat += int(s)
            clamped += int(cl)
            if k % 50 == 0:
                err.append(np.abs(q - qr).max())
    return (times, cpu), dict(saturated_ticks=sat, clamped_ticks=clamped,
                       max_abs_tracking_error=float(max(err)) if err else float('nan'),
                       final_tau_hat=[float(v) for v in tau_hat],
                       substeps_per_advance=(observer.substeps_total / (warmup + iters)
                                             if hasattr(observer, 'substeps_total') else None))


def phantom_case(kind, iters, warmup, naive=False):
    model = PhantomOmniModel()                       # nominal (Table S1)
    true = PhantomOmniModel(PHANTOM_TRUE_ALPHA)
    ref = SinusoidReference(*(np.asarray(REF[k], float) for k in ('offsets', 'amplitudes', 'frequencies',
                                                                   'phases')))
    q0 = ref(0.0)[0]
    inertia = np.diag(model.mass_matrix(q0)).copy()   # observer.ldob_inertia 0 -> diag M(q_r(0))
    bound = np.full(2, 0.5)
    if naive:
        obs = NaiveZohNDOB(model, ALPHA_D * NU2, bound=bound)
    else:
        obs = make_el_observer(kind, model, alpha=ALPHA_D * NU2, ldob_inertia=inertia, ldob_cutoff=np.ones(2),
                               velocity_inertia=inertia, g_reac=100.0, torque_constant=1.0, bound=bound,
                               ldob_use_model=True)
    ctc = ComputedTorqueController(model, [1.4, 1.4], [0.5, 0.5], 'torque', np.full(2, 1.0))

    def accel(q, qd, tau, t):
        d = true.payload_torque(q, PAYLOAD_KG) + np.array([0.01 * math.sin(3.0 * t), 0.01 * math.cos(5.0 * t)])
        return true.forward_dynamics(q, qd, tau + d)

    # start slightly off the reference (a small initial error), at rest like the plant config
    return el_closed_loop(model, obs, ctc, ref, accel, q0 + np.array([0.01, -0.01]), np.zeros(2),
                          iters, warmup)


# --------------------------------------------------------------------------- 6-joint pinocchio arm
SIX_LINKS = [  # (name, length along z [m], mass [kg], radius [m], axis of the joint at its base)
    ('link1', 0.15, 4.0, 0.06, '0 0 1'),
    ('link2', 0.40, 3.0, 0.05, '0 1 0'),
    ('link3', 0.35, 2.0, 0.04, '0 1 0'),
    ('link4', 0.10, 1.0, 0.04, '0 0 1'),
    ('link5', 0.10, 0.8, 0.035, '0 1 0'),
    ('link6', 0.05, 0.3, 0.03, '0 0 1'),
]


def six_joint_urdf():
    parts = ['<?xml version="1.0"?>', '<robot name="six_r_bench">', '<link name="base"/>']
    parent, offset = 'base', 0.05
    for i, (name, length, m, r, axis) in enumerate(SIX_LINKS):
        ixx = m * (3 * r * r + length * length) / 12.0
        izz = m * r * r / 2.0
        parts.append(f'<link name="{name}"><inertial><origin xyz="0 0 {length / 2!r}" rpy="0 0 0"/>'
                     f'<mass value="{m!r}"/><inertia ixx="{ixx!r}" iyy="{ixx!r}" izz="{izz!r}" '
                     f'ixy="0" ixz="0" iyz="0"/></inertial></link>')
        parts.append(f'<joint name="joint{i + 1}" type="revolute"><parent link="{parent}"/>'
                     f'<child link="{name}"/><origin xyz="0 0 {offset!r}" rpy="0 0 0"/>'
                     f'<axis xyz="{axis}"/><limit lower="-6.3" upper="6.3" effort="300" velocity="10"/></joint>')
        parent, offset = name, length
    parts.append('</robot>')
    return '\n'.join(parts)


def pinocchio_case(iters, warmup):
    from dob_control_ros.models.pinocchio_model import PinocchioModel
    xml = six_joint_urdf()
    model = PinocchioModel.from_urdf_string(xml)
    plant = PinocchioModel.from_urdf_string(xml)      # own pin.Data: the plant does not warm the controller's
    n = model.dof
    w = np.full(n, 2.5132741228718345)
    ref = SinusoidReference(np.array([0.0, 0.6, -1.0, 0.0, 0.8, 0.0]), np.full(n, 0.3), w, np.linspace(0, 2.5, n))
    q0 = ref(0.0)[0]
    nu2 = nu2_bound({'observer.nu2': 0.0, 'reference.frequencies': list(w)}, model, ref, samples=100)
    lam_scalar = max(float(np.max(np.real(np.linalg.eigvals(ALPHA_D * nu2 * np.linalg.inv(model.mass_matrix(ref(t)[0]))))))
                     for t in np.linspace(0.0, 2.5, 50))
    # X^-1 = alpha_d M(q_r(0)): L = alpha_d M(q0) M(q)^-1 ~ alpha_d I on the path (one Euler step per tick);
    # the scalar X = (alpha_d nu_2)^-1 I would need ceil(dt lambda_max) substeps (reported).
    X = np.linalg.inv(ALPHA_D * model.mass_matrix(q0))
    X = 0.5 * (X + X.T)
    obs = EulerLagrangeNDOB(model, X=X, bound=np.full(n, 50.0))
    ctc = ComputedTorqueController(model, np.full(n, 400.0), np.full(n, 40.0), 'acceleration', np.full(n, 300.0))
    d0 = np.array([0.5, 0.5, 0.3, 0.05, 0.02, 0.002])

    def accel(q, qd, tau, t):
        return plant.forward_dynamics(q, qd, tau + d0 * (1.0 + 0.2 * math.sin(3.0 * t)))

    times, info = el_closed_loop(model, obs, ctc, ref, accel, q0 + 0.01, np.zeros(n), iters, warmup)
    info.update(dof=n, nu2=nu2, scalar_alpha_substeps=int(math.ceil(DT * lam_scalar)),
                lambda_max_L_path=float(max(np.max(np.real(np.linalg.eigvals(obs.gain(ref(t)[0]))))
                                            for t in np.linspace(0.0, 2.5, 50))))
    return times, info


# --------------------------------------------------------------------------- teleoperation side
def teleop_case(iters, warmup, full_node_compute):
    # master_controller of config/teleop_base.yaml
    nominal = TwoLinkPlanarArm(2.82, 2.36, 0.62, 0.56, kinematic_lengths=(0.5, 0.5))
    side = FourChannelSide(nominal, 'master', [50.0, 50.0], [50.0, 50.0], [1.0, 1.0], [1.0, 1.0], [50.0, 50.0],
                           gamma=1.0, use_observer=True, signal_filter_hz=2.0, use_acceleration_channel=True,
                           estimate_bound=np.full(2, 500.0))
    true_m = TwoLinkPlanarArm(2.3, 2.3, 0.5, 0.5)
    slave = TwoLinkPlanarArm(1.5, 1.5, 0.5, 0.5)
    T = warmup + iters + 1
    t = np.arange(T) * TELEOP_DT
    d30, d45, d81 = math.radians(30.0), math.radians(45.0), math.radians(81.5)
    mid, amp = 0.5 * (d45 + d81), 0.5 * (d81 - d45)
    w1, w2 = 0.7, 0.5

    def traj(t, lag):
        tt = t - lag
        q = np.stack([d30 + 0.03 * np.sin(w1 * tt), mid - amp * np.cos(w2 * tt)], 1)
        qd = np.stack([0.03 * w1 * np.cos(w1 * tt), amp * w2 * np.sin(w2 * tt)], 1)
        qdd = np.stack([-0.03 * w1 ** 2 * np.sin(w1 * tt), amp * w2 ** 2 * np.cos(w2 * tt)], 1)
        return q, qd, qdd

    Qm, QDm, QDDm = traj(t, 0.0)
    Qs, QDs, QDDs = traj(t, 0.05)          # slave lags the master by 50 ms
    FH = np.stack([2.0 * np.sin(1.3 * t), 1.0 * np.cos(0.9 * t)], 1)
    FE = np.stack([0.3 * np.sin(0.8 * t), 0.2 * np.cos(1.1 * t)], 1)
    # measured effort = inverse dynamics of the true master: M q'' + N = tau + J^T f_h + tau_d
    TAU = np.empty((T, 2))
    OX, OXD, OXDD = np.empty((T, 2)), np.empty((T, 2)), np.empty((T, 2))
    for k in range(T):
        q, qd, qdd = Qm[k], QDm[k], QDDm[k]
        tau_d = np.array([0.5 * math.sin(2.0 * t[k]), 0.3])
        TAU[k] = true_m.mass_matrix(q) @ qdd + true_m.nonlinear_effects(q, qd) - true_m.jacobian(q).T @ FH[k] - tau_d
        qs, qds, qdds = Qs[k], QDs[k], QDDs[k]
        js = slave.jacobian(qs)
        OX[k], OXD[k] = slave.forward_kinematics(qs), js @ qds
        OXDD[k] = slave.jacobian_dot(qs, qds) @ qds + js @ qdds
    model = nominal
    side.reset()
    times, cpu = np.empty(iters), np.empty(iters)
    pc, tc = time.perf_counter, time.thread_time
    for k in range(1, T):
        q, qd, qdd, tau = Qm[k], QDm[k], QDDm[k], TAU[k]
        ox, oxd, oxdd, fh, fe = OX[k], OXD[k], OXDD[k], FH[k], FE[k]
        if full_node_compute:
            c0 = tc()
            t0 = pc()
            x, xd, xdd = side.cartesian_state(q, qd, qdd)
            dx, dxd = x - ox, xd - oxd
            f_applied = np.linalg.solve(model.jacobian(q).T, tau)
            side.observe(q, qd, qdd, f_applied, fh, fe, dx, dxd, TELEOP_DT)
            out = side.control(q, qd, ox, oxd, oxdd, fh, fe, TELEOP_DT)
            t1 = pc()
            c1 = tc()
        else:
            x, xd, xdd = side.cartesian_state(q, qd, qdd)
            dx, dxd = x - ox, xd - oxd
            f_applied = np.linalg.solve(model.jacobian(q).T, tau)
            c0 = tc()
            t0 = pc()
            side.observe(q, qd, qdd, f_applied, fh, fe, dx, dxd, TELEOP_DT)
            out = side.control(q, qd, ox, oxd, oxdd, fh, fe, TELEOP_DT)
            t1 = pc()
            c1 = tc()
        if k > warmup:
            times[k - warmup - 1] = t1 - t0
            cpu[k - warmup - 1] = c1 - c0
    return (times, cpu), dict(final_f_hat=[float(v) for v in out['f_hat']], saturation_count=side.saturation_count,
                       max_abs_f_hat=float(np.max(np.abs(out['f_hat']))))


# --------------------------------------------------------------------------- main
def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--iters', type=int, default=20000, help='timed steps per case (>= 20000 for the report)')
    ap.add_argument('--warmup', type=int, default=1000, help='untimed steps before each timed block')
    ap.add_argument('--rounds', type=int, default=4, help='blocks per case, run round robin over the cases')
    args = ap.parse_args(argv)
    n, w = args.iters, args.warmup
    wall0 = time.perf_counter()

    env = dict(python=platform.python_version(), numpy=np.__version__, scipy=scipy.__version__,
               machine=platform.machine(), cpu_count=os.cpu_count(), gc_enabled=gc.isenabled())
    try:
        import pinocchio
        env['pinocchio'] = pinocchio.__version__
    except ImportError:
        env['pinocchio'] = None
    try:
        env['loadavg_start'] = [round(v, 2) for v in os.getloadavg()]
    except OSError:
        pass
    try:
        import psutil  # noqa: F401
        f = psutil.cpu_freq()
        if f is not None:
            env['cpu_freq_mhz'] = dict(current=f.current, min=f.min, max=f.max)
    except Exception:  # psutil missing (or no frequency info): skip it
        pass
    env['timer_overhead_us'] = timer_overhead()

    cases = [('phantom_ndob', lambda i: phantom_case('ndob', i, w)),
             ('phantom_none', lambda i: phantom_case('none', i, w)),
             ('phantom_ldob', lambda i: phantom_case('ldob', i, w)),
             ('phantom_velocity_ldob', lambda i: phantom_case('velocity_ldob', i, w)),
             ('phantom_ndob_naive_zoh_expm', lambda i: phantom_case('ndob', i, w, naive=True)),
             ('teleop_master_observe_control', lambda i: teleop_case(i, w, False)),
             ('teleop_master_node_compute', lambda i: teleop_case(i, w, True))]
    try:
        import pinocchio  # noqa: F401
        cases.append(('pin6_ndob', lambda i: pinocchio_case(i, w)))
    except ImportError as exc:
        print(f'pinocchio not available ({exc}): 6-joint case skipped')
    # Round robin: each case runs `rounds` blocks of n / rounds timed steps (each block a fresh closed
    # loop after its own warm-up), the case order rotating per round, so that the load of the other
    # processes on this machine is spread over all cases instead of landing on whichever ran first.
    rounds = max(1, args.rounds)
    per = [n // rounds + (1 if r < n % rounds else 0) for r in range(rounds)]
    parts = {k: ([], []) for k, _ in cases}
    info = {}
    for r in range(rounds):
        for j in range(len(cases)):
            k, fn = cases[(j + r) % len(cases)]
            (tw, tcpu), inf = fn(per[r])
            parts[k][0].append(tw)
            parts[k][1].append(tcpu)
            prev = info.get(k)
            if prev is not None:
                for c in ('saturated_ticks', 'clamped_ticks', 'saturation_count'):
                    if c in inf:
                        inf[c] += prev[c]
                for c in ('max_abs_tracking_error', 'max_abs_f_hat'):
                    if c in inf:
                        inf[c] = max(inf[c], prev[c])
            info[k] = inf
    results = {k: (np.concatenate(v[0]), np.concatenate(v[1])) for k, v in parts.items()}
    st = {k: stats_us(v[0]) for k, v in results.items()}
    cpu_st = {k: stats_us(v[1]) for k, v in results.items()}

    budget = {k: (TELEOP_DT if k.startswith('teleop') else DT) for k in st}
    m = PhantomOmniModel()
    lam = np.real(np.linalg.eigvals(ALPHA_D * NU2 * np.linalg.inv(m.mass_matrix(np.array([0.4, 1.1])))))
    zoh_gain = [float(v * DT / (1.0 - math.exp(-v * DT))) for v in sorted(lam)]
    ref = SinusoidReference(*(np.asarray(REF[k], float) for k in ('offsets', 'amplitudes', 'frequencies', 'phases')))
    nu2_ref = nu2_bound({'observer.nu2': 0.0, 'reference.frequencies': REF['frequencies']}, m, ref)

    print(f'EL controller step benchmark: {n} timed steps per case in {rounds} round-robin blocks, each after '
          f'{w} warm-up steps, one process, '
          f'time.perf_counter (overhead {env["timer_overhead_us"]:.3f} us/pair, not subtracted), gc on as in the node')
    print(f'  python {env["python"]}, numpy {env["numpy"]}, scipy {env["scipy"]}, pinocchio {env["pinocchio"]}, '
          f'{env["cpu_count"]} CPUs, load average at start {env.get("loadavg_start")}')
    if 'cpu_freq_mhz' not in env:
        print('  CPU frequency: not reported (psutil not available)')
    else:
        print(f'  CPU frequency [MHz]: {env["cpu_freq_mhz"]}')
    print(f'  PHANToM: alpha = alpha_d nu_2 = {ALPHA_D:g} * {NU2:g} = {ALPHA_D * NU2:g} (nu_2 of this reference '
          f'recomputed: {nu2_ref:.5f}); L eigenvalues at q_r(0) {np.round(sorted(lam), 1)} 1/s')
    hdr = f'  {"case":<32s} {"median":>8s} {"p90":>8s} {"p99":>8s} {"max":>9s} {"mean":>8s}  [us]  p99/period   thread-CPU p50/p99 [us]'
    print(hdr)
    labels = {
        'phantom_ndob': 'PHANToM CTC + NDOB (step 1)',
        'phantom_none': 'PHANToM CTC, no DOB',
        'phantom_ldob': 'PHANToM CTC + LDOB (Fig. 3)',
        'phantom_velocity_ldob': 'PHANToM CTC + velocity LDOB [60]',
        'phantom_ndob_naive_zoh_expm': 'PHANToM CTC + NDOB naive ZOH/expm',
        'teleop_master_observe_control': 'teleop master observe+control',
        'teleop_master_node_compute': 'teleop master node compute',
        'pin6_ndob': '6-joint pinocchio CTC + NDOB',
    }
    for k, s in st.items():
        print(f'  {labels[k]:<32s} {s["median_us"]:8.1f} {s["p90_us"]:8.1f} {s["p99_us"]:8.1f} {s["max_us"]:9.1f} '
              f'{s["mean_us"]:8.1f}  {s["p99_us"] / (budget[k] * 1e6):9.3f} of {budget[k] * 1e3:g} ms  '
              f'{cpu_st[k]["median_us"]:7.1f} {cpu_st[k]["p99_us"]:7.1f}')
    print('  (thread-CPU: time.thread_time around the same step. A wall tail without a CPU tail is the process '
          'being descheduled; a VM-level stall (hypervisor steal) is billed to the running thread as well, so a '
          'tail in both columns is not necessarily the step doing more work)')
    s1 = st['phantom_ndob']
    nv = st['phantom_ndob_naive_zoh_expm']
    ratio_med = nv['median_us'] / s1['median_us']
    ratio_p99 = nv['p99_us'] / s1['p99_us']
    print(f'  step 1 p99 / 1 ms budget = {s1["p99_us"] / 1e3:.4f} (max / budget {s1["max_us"] / 1e3:.4f})')
    print(f'  naive ZOH/expm NDOB step / package NDOB step: median {ratio_med:.2f}x, p99 {ratio_p99:.2f}x. '
          f'The naive one is also BIASED (el_dob.py docstring): it scales the M q\'\' part of the estimate '
          f'by dt lam / (1 - exp(-dt lam)) = {zoh_gain[0]:.3f}, {zoh_gain[1]:.3f} at q_r(0)')
    i1 = info['phantom_ndob']
    print(f'  step 1 loop: Euler substeps per advance {i1["substeps_per_advance"]:.3f}, estimate clamped on '
          f'{i1["saturated_ticks"]} ticks, torque clamped on {i1["clamped_ticks"]}, max |q - q_r| '
          f'{i1["max_abs_tracking_error"]:.2e} rad, final tau_hat {np.round(i1["final_tau_hat"], 4)} N m')
    if 'pin6_ndob' in info:
        p6 = info['pin6_ndob']
        print(f'  6-joint: X^-1 = alpha_d M(q_r(0)), lambda_max(L) on the path {p6["lambda_max_L_path"]:.0f} 1/s, '
              f'substeps per advance {p6["substeps_per_advance"]:.3f}; the scalar alpha_d nu_2 '
              f'(nu_2 = {p6["nu2"]:.3f}) would need {p6["scalar_alpha_substeps"]} Euler substeps per 1 ms tick; '
              f'step / PHANToM step (median) {st["pin6_ndob"]["median_us"] / s1["median_us"]:.2f}x')
    it = info['teleop_master_node_compute']
    print(f'  teleop: max |f_hat| {it["max_abs_f_hat"]:.2f} N, estimate clamped {it["saturation_count"]} times')
    wall = time.perf_counter() - wall0
    try:
        env['loadavg_end'] = [round(v, 2) for v in os.getloadavg()]
    except OSError:
        pass
    print(f'  wall time {wall:.1f} s, load average at end {env.get("loadavg_end")}')
    out = dict(benchmark='bench_el_step', iters=n, warmup=w, rounds=rounds, env=env, stats=st, thread_cpu_stats=cpu_st,
               budget_s=budget, step1_p99_over_budget=s1['p99_us'] / 1e3,
               naive_over_ndob_median=ratio_med, naive_over_ndob_p99=ratio_p99,
               naive_zoh_inertial_gain_at_qr0=zoh_gain, alpha=ALPHA_D * NU2, nu2_recomputed=nu2_ref,
               info=info, wall_s=wall)
    print(json.dumps(out))
    return 0


if __name__ == '__main__':
    sys.exit(main())
