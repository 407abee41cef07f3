"""Offline re-run of the teleoperation nodes (seed 003, (61)-(70)) on their bag, through the nodes' own loop
objects (loops.TeleopSideLoop, loops.TeleopObserverLoop) and the same message reading (loops.teleop_sample).

With trigger: state each own sample k is stepped once with the other side's channel and force of sample k-1
(the held start state: with the other's start state), so the recorded messages name every input of every step
and the re-run is exact: the command, the estimate and the own channel agree to 0.0 (measured). A run with
trigger: timer used whatever arrived last, which the bag does not pin down: it is refused.

What-if (changed parameters): the observer is scored against the lumped disturbance computed from the bag
(checks.py's eq. 24 form, as a joint torque J^T (f_hat - f_d)) over the metrics window. The recording stays
open loop: the states, the other side's channel and the applied torques are the recorded ones, so a changed
NDOB is scored on the same trajectory (its changed commands are computed, not applied). No rclpy."""
import numpy as np

from dob_control_ros.evaluation.metrics import stamp_ns
from dob_control_ros.evaluation.params import flat_params
from dob_control_ros.systems.euler_lagrange import interface as iface
from dob_control_ros.systems.euler_lagrange.loops import TeleopObserverLoop, TeleopSideLoop, teleop_sample
from dob_control_ros.systems.euler_lagrange.schema import (TELEOP_PARAMS, per_joint, teleop_model,
                                                           teleop_side_from_params)


class TeleopReplayError(RuntimeError):
    """The run cannot be re-run (timer trigger, missing topics)."""


def _by_stamp(msgs, topic):
    return {stamp_ns(m): m for _, m in msgs.get(topic, [])}


def _inputs(msgs, cp):
    """Per recorded topic {stamp: message} of one side's inputs and outputs."""
    pre, other = cp['topic_prefix'], cp['other_prefix']
    master = cp['role'] == 'master'
    own_w, other_w = ((cp['master_prefix'], cp['slave_prefix']) if master else (cp['slave_prefix'], cp['master_prefix']))
    t = {'state': iface.topic(pre, iface.JOINT_STATES), 'truth': iface.topic(pre, iface.SIM_TRUTH),
         'own_wrench': iface.topic(own_w, iface.SENSED_WRENCH), 'other_wrench': iface.topic(other_w, iface.SENSED_WRENCH),
         'channel': iface.topic(other, iface.CHANNEL), 'own_channel': iface.topic(pre, iface.CHANNEL),
         'command': iface.topic(pre, iface.JOINT_COMMANDS), 'estimate': iface.topic(pre, iface.ESTIMATE),
         'node_estimate': iface.topic(pre, iface.FORCE_ESTIMATE)}
    need = ('state', 'truth', 'own_wrench', 'other_wrench', 'channel', 'command')
    missing = [t[k] for k in need if not msgs.get(t[k])]
    if missing:
        raise TeleopReplayError(f'the bag has no {", ".join(missing)}: the teleoperation cannot be re-run')
    out = {k: _by_stamp(msgs, v) for k, v in t.items()}
    out['truth'] = {s: (m.points[0].accelerations if m.points else ()) for s, m in out['truth'].items()}
    return out


def _samples(cp, n, data, with_node_estimate, steps_from='command'):
    """(stamp, why, sample) of every step the node took, in order: one per distinct stamp of its output
    (`steps_from`: the controller's commands, the observer node's estimates)."""
    period = int(round(cp['control_period'] * 1e9))
    stamps = sorted(data[steps_from])
    start = stamps[0]
    master = cp['role'] == 'master'
    for s in stamps:
        o = s - period if s > start else s
        parts = [data['state'].get(s), data['truth'].get(s), data['channel'].get(o), data['own_wrench'].get(s),
                 data['other_wrench'].get(o)]
        est = data['node_estimate'].get(s) if with_node_estimate else None
        if any(p is None for p in parts) or (with_node_estimate and est is None):
            yield s, 'unrecorded', None
            continue
        js, acc, ch, own, fo = parts
        fh, fe = (own, fo) if master else (fo, own)
        why, sample = teleop_sample(n, js, acc, ch, fh, fe, est)
        yield s, why, sample


def _vec(m):
    return np.array([m.wrench.force.x, m.wrench.force.y])


def _diff(a, b):
    """max |a - b|, NaN equal to NaN (a rejected sample's estimate), NaN against a number: inf."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    both = np.isnan(a) & np.isnan(b)
    if np.any(np.isnan(a) != np.isnan(b)):
        return float('inf')
    return float(np.max(np.abs(np.where(both, 0.0, a - b)), initial=0.0))


def rerun_side(params, msgs, node, controller=None):
    """Re-run the controller `node` (with `controller` given: `node` is the teleop observer node of that
    controller, with its own, shared, section) over its recorded steps: {stamp: (tau, f_hat, x)} re-run, and
    the comparison with what was recorded."""
    observer_node = controller is not None
    ran = (params.get('scenario_runner') or {}).get('ros__parameters', {}).get('nodes') or []
    if node not in ran:
        hint = f' (observer.mode embedded): re-run --node {controller}' if observer_node else ''
        raise TeleopReplayError(f"this run had no {node} node{hint}; its nodes: {', '.join(ran)}")
    cp = flat_params(params, node, TELEOP_PARAMS)
    ctrl = flat_params(params, controller, TELEOP_PARAMS) if observer_node else cp
    if cp['trigger'] != 'state':
        raise TeleopReplayError(f"{node} ran with trigger: {cp['trigger']} (the newest inputs on a timer, not pinned "
                                'down by the bag): only trigger: state is re-run')
    model = teleop_model(cp)
    n = model.dof
    side = teleop_side_from_params(cp, model)
    node_mode = ctrl['observer.mode'] == 'node' and ctrl['observer.enabled']
    if observer_node and not node_mode:
        raise TeleopReplayError(f'{controller} ran with its embedded NDOB (observer.mode embedded): no observer node')
    data = _inputs(msgs, cp)
    if node_mode and not data['node_estimate']:
        raise TeleopReplayError(f"the bag has no {iface.topic(cp['topic_prefix'], iface.FORCE_ESTIMATE)}")
    loop = (TeleopObserverLoop(side) if observer_node else
            TeleopSideLoop(side, per_joint(cp, 'safe_damping', n), cp['control_period'], external_observer=node_mode))
    worst = {'tau': 0.0, 'f_hat': 0.0, 'channel': 0.0}
    rerun, counts = {}, {'stepped': 0, 'rejected': 0, 'unrecorded': 0}
    for s, why, sample in _samples(cp, n, data, node_mode and not observer_node,
                                   'node_estimate' if observer_node else 'command'):
        if why == 'unrecorded':
            counts['unrecorded'] += 1
            continue
        if why is not None:
            counts['rejected'] += 1
            continue
        res = loop.step(sample)
        counts['stepped'] += 1
        rerun[s] = (res.tau, res.f_hat, res.x)
        if observer_node:
            rec = data['node_estimate'].get(s)
            if rec is not None:
                worst['f_hat'] = max(worst['f_hat'], _diff(res.f_hat, _vec(rec)))
            continue
        worst['tau'] = max(worst['tau'], _diff(res.tau, data['command'][s].effort))
        if s in data['estimate']:
            worst['f_hat'] = max(worst['f_hat'], _diff(res.f_hat, _vec(data['estimate'][s])))
        ch = data['own_channel'].get(s)
        if ch is not None and ch.points:
            tr = ch.points[0].transforms[0].translation
            worst['channel'] = max(worst['channel'], _diff(res.x, [tr.x, tr.y]))
    if observer_node:
        worst = {'f_hat': worst['f_hat']}
    return cp, model, rerun, counts, worst


def estimation_rms(cp, model, msgs, estimates, window_start_s):
    """RMS over samples from window_start_s (after the node's first step) of |J^T f_hat - tau_d| [N m], with
    tau_d = M q'' + N - tau - J^T f_sensed in the node's nominal model (as checks.py's teleoperation metric)."""
    pre = cp['topic_prefix']
    js = _by_stamp(msgs, iface.topic(pre, iface.JOINT_STATES))
    truth = _by_stamp(msgs, iface.topic(pre, iface.SIM_TRUTH))
    sensed = _by_stamp(msgs, iface.topic(pre, iface.SENSED_WRENCH))
    t0 = min(estimates)
    errs = []
    for s, f_hat in sorted(estimates.items()):
        if (s - t0) * 1e-9 < window_start_s or s not in truth or s not in sensed or not np.all(np.isfinite(f_hat)):
            continue
        m = js[s]
        q, qd, tau = np.array(m.position), np.array(m.velocity), np.array(m.effort)
        qdd = np.array(truth[s].points[0].accelerations)
        jac = model.jacobian(q)
        tau_d = model.mass_matrix(q) @ qdd + model.nonlinear_effects(q, qd) - tau - jac.T @ _vec(sensed[s])
        errs.append(jac.T @ f_hat - tau_d)
    e = np.array(errs)
    return float(np.sqrt(np.mean(np.sum(e ** 2, axis=1)))) if len(e) else float('nan')


def replay_report(run_dir, params, msgs, what_if, node, observer_node=False, controller=None):
    """The python -m dob_control_ros.replay report of a teleoperation controller (observer_node: of the
    teleop observer node of `controller`)."""
    from dob_control_ros.evaluation.checks import checks_config
    cp, model, rerun, counts, worst = rerun_side(params, msgs, node, controller if observer_node else None)
    out = {'compared': counts['stepped'], 'rejected_samples': counts['rejected'],
           'unrecorded_samples': counts['unrecorded'], 'max_abs_diff': max(worst.values()), 'max_abs_diff_by': worst,
           'deterministic': True}
    what = f'{node} (teleop observer node)' if observer_node else f"{node} (observer {cp['observer.mode']})"
    if not what_if:
        parts = ', '.join(f'{k} {v:.3g}' for k, v in worst.items())
        out['summary'] = (f'{what}: {counts["stepped"]} steps re-run, max |recorded - re-run| = {out["max_abs_diff"]:.3g} '
                          f'({parts}; deterministic: 0 expected)')
        return out
    w0 = float(checks_config(params).get('window_start_s', 2.0))
    recorded = {s: _vec(m) for s, m in _by_stamp(
        msgs, iface.topic(cp['topic_prefix'], iface.FORCE_ESTIMATE if observer_node else iface.ESTIMATE)).items()}
    out['estimation_rms_recorded'] = estimation_rms(cp, model, msgs, recorded, w0)
    out['estimation_rms_rerun'] = estimation_rms(cp, model, msgs, {s: r[1] for s, r in rerun.items()}, w0)
    out['summary'] = (f'{what}: {counts["stepped"]} steps re-run with changed parameters; RMS NDOB error '
                      f'|J^T (f_hat - f_d)| from {w0:g} s: recorded {out["estimation_rms_recorded"]:.3g} N m, '
                      f're-run {out["estimation_rms_rerun"]:.3g} N m')
    return out


def replay_master_controller(run_dir, params, msgs, what_if):
    return replay_report(run_dir, params, msgs, what_if, 'master_controller')


def replay_slave_controller(run_dir, params, msgs, what_if):
    return replay_report(run_dir, params, msgs, what_if, 'slave_controller')


def replay_master_observer(run_dir, params, msgs, what_if):
    return replay_report(run_dir, params, msgs, what_if, 'master_observer', True, 'master_controller')


def replay_slave_observer(run_dir, params, msgs, what_if):
    return replay_report(run_dir, params, msgs, what_if, 'slave_observer', True, 'slave_controller')
