"""Second implementations of the observers, written from the seeds' equations for the tests only.

The offline replays re-run the very objects the nodes ran, so they prove determinism, not correctness: a
sign slip in an observer is reproduced by its own replay. These references are written independently, in
the seeds' notation (their own gradients by central differences, the seeds' matrix forms instead of the
simplified scalar products in observers/), and fed with the inputs a recorded run used; they must give
the recorded estimates to floating-point accuracy.

  * seed 000, Case 1 (DOB1):  z1' = -l1(xi) [B2 (q1(xi) + z1) + B1 u],  d_hat = z1 + q1,
                              q1 = L1 s(xi), l1 = dq1/dxi, s = x cos th + y sin th
  * seed 000, Case 2 (DOB2):  z2' = (W - l2 B2 C) z2 + W q2 - l2 (B2 C q2 + B1 u),  d = z2 + q2, d_v = C d,
                              q2 = L2 s(xi), l2 = dq2/dxi
  * seed 003, (30)-(33):      z' = -L(q) z + L(q) (N(q, q') - tau - p(q')),  tau_hat = z + p(q'),
                              L = X^-1 M^-1(q), p = X^-1 q'

Discretisation (documented in observers/): forward Euler over the interval between two samples with the
state at the interval's start; an interval longer than the observer's sample time (seed 000) or with
dt lambda_max(L) > 1 (seed 003) is split into equal steps along the straight line between the samples.
"""
import math

import numpy as np

from dob_control_ros.models.unicycle import B1, B2


def s_of(xi):
    return xi[0] * math.cos(xi[2]) + xi[1] * math.sin(xi[2])


def grad_s(xi, h=1e-6):
    """ds/dxi by central differences (the observers use the closed form)."""
    xi = np.asarray(xi, dtype=float)
    g = np.empty(3)
    for i in range(3):
        e = np.zeros(3)
        e[i] = h
        g[i] = (s_of(xi + e) - s_of(xi - e)) / (2 * h)
    return g


def _path(xi, xi_next, dt, sample_time):
    """The states at the starts of the Euler steps of one advance, and the step length."""
    xi = np.asarray(xi, dtype=float)
    n = 1 if dt <= sample_time * (1.0 + 1e-9) else math.ceil(dt / sample_time)
    if n == 1 or xi_next is None:
        return [xi] * n, dt / n
    step = np.asarray(xi_next, dtype=float) - xi
    step[2] = math.atan2(math.sin(step[2]), math.cos(step[2]))
    return [xi + (j / n) * step for j in range(n)], dt / n


class Dob1Reference:
    def __init__(self, L1, sample_time, rho):
        self.L1, self.T, self.rho = float(L1), float(sample_time), float(rho)
        self.z = 0.0

    def reset(self, xi, d0):
        self.z = float(d0) - self.L1 * s_of(xi)

    def estimate(self, xi):
        return self.z + self.L1 * s_of(xi)

    def advance(self, xi, u, dt, xi_next):
        for x, h in zip(*self._steps(xi, xi_next, dt)):
            l1 = self.L1 * grad_s(x)
            q1 = self.L1 * s_of(x)
            self.z += h * float(-l1 @ (B2(x[2]) * (q1 + self.z) + B1(x[2], self.rho) @ np.asarray(u)))

    def _steps(self, xi, xi_next, dt):
        states, h = _path(xi, xi_next, dt, self.T)
        return states, [h] * len(states)


class Dob2Reference:
    def __init__(self, frequencies, L2, sample_time, rho):
        m = len(frequencies)
        self.W = np.zeros((2 * m, 2 * m))
        for i, c in enumerate(frequencies):
            self.W[2 * i:2 * i + 2, 2 * i:2 * i + 2] = [[0.0, c], [-c, 0.0]]
        self.C = np.tile([1.0, 0.0], m)[None, :]
        self.L2 = np.asarray(L2, dtype=float).reshape(-1, 1)
        self.T, self.rho = float(sample_time), float(rho)
        self.z = np.zeros(2 * m)

    def reset(self, xi, d0):
        self.z = (np.zeros_like(self.z) if d0 is None else np.asarray(d0, dtype=float)) - self.L2[:, 0] * s_of(xi)

    def state(self, xi):
        return self.z + self.L2[:, 0] * s_of(xi)

    def estimate(self, xi):
        return float((self.C @ self.state(xi))[0])

    def advance(self, xi, u, dt, xi_next):
        states, h = _path(xi, xi_next, dt, self.T)
        for x in states:
            l2 = self.L2 @ grad_s(x)[None, :]                    # (2m x 3) = dq2/dxi
            q2 = self.L2[:, 0] * s_of(x)
            b2 = B2(x[2])[:, None]                                # (3 x 1)
            rate = ((self.W - l2 @ b2 @ self.C) @ self.z + self.W @ q2
                    - l2 @ (b2 @ (self.C @ q2) + B1(x[2], self.rho) @ np.asarray(u)))
            self.z = self.z + h * rate


def replay_wmr_with_reference(msgs, params):
    """Run the seed-000 reference over a recorded run with the controller's per-tick protocol (the protocol in
    systems/wheeled_robot/observer_replay.py: events, the odometry sample, observer_dt and observer_u of each tick); returns
    (reference estimates, recorded estimates) as arrays."""
    from dob_control_ros.systems.wheeled_robot import interface as wi
    from dob_control_ros.evaluation.metrics import stamp_ns
    from dob_control_ros.evaluation.params import get_path, node_params, parse_float
    from dob_control_ros.systems.wheeled_robot.loops import odom_to_xi
    from dob_control_ros.systems.wheeled_robot.observer_replay import sort_by_tick, status_dicts
    from dob_control_ros.observers.wmr_dob import make_wmr_observer
    cp = node_params(params, 'drmpc_controller')
    node_mode = get_path(cp, 'observer.mode', 'embedded') == 'node'
    if node_mode:        # the wmr_observer node ran the observer: its section, its steps
        cp = {**node_params(params, 'wmr_observer'), 'rho': get_path(cp, 'rho', 0.2)}
    kind = get_path(cp, 'observer.type')
    T, rho = float(get_path(cp, 'control_period')), float(get_path(cp, 'rho', 0.2))
    if kind == 'dob1':
        ref = Dob1Reference(get_path(cp, 'observer.dob1_gain', 10.0), T, rho)
    elif kind == 'dob2':
        freqs = get_path(cp, 'observer.dob2_frequencies', [1.0, 2.0])
        # L2 is a design input (pole placement, checked against its poles elsewhere), taken from the node's object
        L2 = make_wmr_observer('dob2', T, dob2_frequencies=freqs,
                               dob2_poles=get_path(cp, 'observer.dob2_poles', [-2.0, -2.5, -3.0, -3.5])).L
        ref = Dob2Reference(freqs, L2, T, rho)
    else:
        raise ValueError(f'no reference for observer {kind!r}')
    odom = {stamp_ns(m): m for _, m in reversed(msgs.get(wi.ROBOT_ODOM, []))}
    previous = prev_xi = None
    ours, recorded = [], []
    if node_mode:
        steps = sorted(status_dicts(msgs.get(wi.OBSERVER_STATUS, []), wi.OBSERVER_STATUS_NAME),
                       key=lambda s: int(s[1]['step']))
        for _, st in steps:
            xi = np.asarray(odom_to_xi(odom[int(st['odom_stamp_ns'])]), dtype=float)
            if st['event'] == 'reset':
                ref.reset(xi, (0.0 if previous is None else previous) if kind == 'dob1' else previous)
            else:
                ref.advance(prev_xi, (parse_float(st['u_v']), parse_float(st['u_w'])), parse_float(st['dt']), xi)
            ours.append(ref.estimate(xi))
            recorded.append(parse_float(st['d_hat']))
            previous = ours[-1] if kind == 'dob1' else ref.state(xi)
            prev_xi = xi
        return np.array(ours), np.array(recorded)
    for _, st in sort_by_tick(status_dicts(msgs.get(wi.MPC_STATUS, []))):
        event = st.get('observer_event', 'none')
        xi = None
        if st.get('odom_stamp_ns', '').lstrip('-').isdigit() and int(st['odom_stamp_ns']) in odom:
            xi = np.asarray(odom_to_xi(odom[int(st['odom_stamp_ns'])]), dtype=float)
        if event == 'reset':
            if kind == 'dob1':
                ref.reset(xi, 0.0 if previous is None else previous)
            else:
                ref.reset(xi, previous)
        elif event == 'advance':
            u = (parse_float(st['observer_u_v']), parse_float(st['observer_u_w']))
            ref.advance(prev_xi, u, parse_float(st['observer_dt']), xi)
        if event in ('reset', 'advance'):
            ours.append(ref.estimate(xi))
            recorded.append(parse_float(st['d_hat']))
            previous = ours[-1] if kind == 'dob1' else ref.state(xi)
        prev_xi = xi
    return np.array(ours), np.array(recorded)


class ElNdobReference:
    """(30)-(33) with X = alpha^-1 I on a model with mass_matrix and nonlinear_effects."""

    def __init__(self, model, alpha):
        self.model, self.alpha = model, float(alpha)
        self.z = None

    def reset(self, qd):
        self.z = -self.alpha * np.asarray(qd, dtype=float)

    def estimate(self, qd):
        return self.z + self.alpha * np.asarray(qd, dtype=float)

    def advance(self, q, qd, tau, dt, q1, qd1):
        L = self.alpha * np.linalg.inv(self.model.mass_matrix(q))
        lam = float(np.max(np.linalg.eigvals(L).real))
        n = math.ceil(dt * lam - 1e-12) if dt * lam > 1.0 else 1
        for j in range(n):
            s = j / n
            qj, qdj = q + s * (q1 - q), qd + s * (qd1 - qd)
            L = self.alpha * np.linalg.inv(self.model.mass_matrix(qj))
            self.z = self.z + (dt / n) * (-L @ self.z + L @ (self.model.nonlinear_effects(qj, qdj) - tau
                                                             - self.alpha * qdj))


def replay_ctc_with_reference(msgs, params, controller='phantom_controller'):
    """Run the seed-003 NDOB reference over a recorded CTC run in the controller's order (its P/controller/state
    messages: the sample each tick used, by stamp), with the plant-reported effort as the applied torque;
    returns (reference estimates, recorded estimates) as (ticks x joints) arrays. alpha = alpha_d nu_2 with nu_2
    the largest eigenvalue of M over the reference, recomputed here on a fine grid."""
    from dob_control_ros.systems.euler_lagrange import interface as iface
    from dob_control_ros.evaluation.params import flat_params
    from dob_control_ros.evaluation.metrics import stamp_ns
    from dob_control_ros.systems.euler_lagrange.schema import CTC_PARAMS, SinusoidReference, make_model, per_joint
    cp = flat_params(params, controller, CTC_PARAMS)
    assert cp['observer.type'] == 'ndob' and cp['observer.alpha'] == 0.0 and cp['observer.nu2'] == 0.0
    model = make_model(cp)
    ref_traj = SinusoidReference(*(per_joint(cp, k, model.dof) for k in (
        'reference.offsets', 'reference.amplitudes', 'reference.frequencies', 'reference.phases')))
    w = min(f for f in cp['reference.frequencies'] if f > 0)
    nu2 = max(np.linalg.eigvalsh(model.mass_matrix(ref_traj(t)[0])).max()
              for t in np.linspace(0.0, 2 * math.pi / w, 4001))
    ref = ElNdobReference(model, cp['observer.alpha_d'] * nu2)
    pre = cp['topic_prefix']
    states = {stamp_ns(m): m for _, m in msgs.get(iface.topic(pre, iface.JOINT_STATES), [])}
    prev = None
    ours, recorded = [], []
    for _, m in msgs.get(iface.topic(pre, iface.CONTROLLER_STATE), []):
        rec = np.array(m.points[0].effort)
        s = stamp_ns(m)
        if not np.all(np.isfinite(rec)) or s not in states:
            continue
        q, qd = np.array(states[s].position), np.array(states[s].velocity)
        if prev is None or (s - prev[0]) * 1e-9 > cp['observer.max_gap_s']:
            ref.reset(qd)
        elif s != prev[0]:
            ref.advance(prev[1], prev[2], np.array(states[s].effort), (s - prev[0]) * 1e-9, q, qd)
        prev = (s, q, qd)
        ours.append(ref.estimate(qd))
        recorded.append(rec)
    return np.array(ours), np.array(recorded)
