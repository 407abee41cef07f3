"""Offline metrics of the multirotor runs (seed 002), from the bag: called through the registry by
evaluation/checks.py (thresholds, report, CLI). No rclpy.

Per controller tick (/quad/controller/status: the odometry stamp it answers, its reference, d_hat, solve figures,
fallback) the position error is the recorded odometry at that stamp minus the tick's reference. Windows in
seconds from the first tick: tracking over [window_start_s, end], the steady offset (|mean error| per axis, the
hover headline) over the last steady_window_s.

The observer is re-run on the bag through its loop object (loops.ObserverLoop, schema.make_observer_loop) with
the recorded odometry and commands, in the order the controller (embedded) or the observer node used them, and
compared with what was recorded (deterministic: 0.0 expected)."""
import numpy as np

from dob_control_ros.evaluation.metrics import finite_or_none as _f, loop_timing, loop_timing_names, message_counts
from dob_control_ros.evaluation.metrics import key_value_rows, stamp_ns
from dob_control_ros.evaluation.params import flat_params
from dob_control_ros.evaluation.report import fmt_sig as _e, runs_of_kind, verdict_cell
from dob_control_ros.systems.multirotor import interface as iface
from dob_control_ros.systems.multirotor.loops import FALLBACKS, model_input, odometry_sample
from dob_control_ros.systems.multirotor.schema import MPC_PARAMS, PLANT_PARAMS, attitude_model_from_params, make_observer_loop

METRICS = loop_timing_names('control') + loop_timing_names('plant') + (
    'duration_s', 'window_start_s', 'ticks', 'tracking_rms_m', 'tracking_rms_x', 'tracking_rms_y', 'tracking_rms_z',
    'tracking_max_m', 'steady_offset_m', 'steady_offset_x', 'steady_offset_y', 'steady_offset_z', 'steady_window_s',
    'solve_time_p50_s', 'solve_time_p99_s', 'solve_time_max_s', 'iterations_max', 'input_rejections', 'input_rejection_fraction',
    'input_rejections_at_start', *(f'fallback_{k}' for k in FALLBACKS), 'fallback_fraction', 'd_hat_final_x',
    'd_hat_final_y', 'd_hat_final_z', 'force_true_x', 'force_true_y', 'force_true_z', 'mass_true',
    'observer_replay_max_abs_diff', 'observer_replay_compared', 'observer_replay_error', 'observer', 'controller',
    'horizon')


def status_rows(msgs, topic=iface.STATUS):
    """[(receive time ns, {key: value})] of a status topic (default /quad/controller/status), values parsed (ints,
    floats, strings)."""
    return key_value_rows(msgs, topic)


def compute(run_dir, params, msgs, cfg):
    cp = flat_params(params, cfg.get('controller', 'mpc_controller'), MPC_PARAMS)
    pp = flat_params(params, cfg.get('plant', 'multirotor_plant'), PLANT_PARAMS)
    rows = status_rows(msgs)
    odom = {stamp_ns(m): m for _, m in msgs.get(iface.ODOMETRY, [])}
    if not rows or not odom:
        raise ValueError('no /quad/controller/status or /quad/odometry in the bag')
    ok_rows = [(lt, r) for lt, r in rows if r.get('input_ok') == 'true']
    first_ok = next((i for i, (_, r) in enumerate(rows) if r.get('input_ok') == 'true'), len(rows))
    m = {'ticks': len(ok_rows), 'input_rejections_at_start': first_ok,
         'input_rejections': sum(1 for _, r in rows[first_ok:] if r.get('input_ok') != 'true'),
         'observer': cp['observer.mode'], 'controller': cp['controller.type'], 'horizon': (
             cp['nonlinear.horizon'] if cp['controller.type'] == 'nonlinear' else cp['mpc.horizon'])}
    m['input_rejection_fraction'] = m['input_rejections'] / max(1, len(rows) - first_ok)
    if not ok_rows:
        raise ValueError('the controller never had a usable sample')
    stamps = np.array([int(r['odom_stamp_ns']) for _, r in ok_rows], dtype=np.int64)
    t = (stamps - stamps[0]) * 1e-9
    pos = np.array([[odom[s].pose.pose.position.x, odom[s].pose.pose.position.y, odom[s].pose.pose.position.z]
                    if s in odom else [np.nan] * 3 for s in stamps])
    ref = np.array([[r['ref_x'], r['ref_y'], r['ref_z']] for _, r in ok_rows])
    err = pos - ref
    w0 = float(cfg.get('window_start_s', 5.0))
    ws = float(cfg.get('steady_window_s', 3.0))
    w = t >= w0
    steady = t >= t[-1] - ws
    m.update({'duration_s': float(t[-1]), 'window_start_s': w0, 'steady_window_s': ws})
    if np.any(w):
        m['tracking_rms_m'] = _f(np.sqrt(np.nanmean(np.sum(err[w] ** 2, axis=1))))
        m['tracking_max_m'] = _f(np.nanmax(np.linalg.norm(err[w], axis=1)))
        for i, ax in enumerate('xyz'):
            m[f'tracking_rms_{ax}'] = _f(np.sqrt(np.nanmean(err[w, i] ** 2)))
    off = np.abs(np.nanmean(err[steady], axis=0))
    m['steady_offset_m'] = _f(np.linalg.norm(off))
    for i, ax in enumerate('xyz'):
        m[f'steady_offset_{ax}'] = _f(off[i])
    solve = np.array([r['solve_time_s'] for _, r in ok_rows], dtype=float)
    m['solve_time_p50_s'] = _f(np.median(solve))
    m['solve_time_p99_s'] = _f(np.percentile(solve, 99))
    m['solve_time_max_s'] = _f(np.max(solve))
    m['iterations_max'] = int(max(r['iterations'] for _, r in ok_rows))
    for k in FALLBACKS:
        m[f'fallback_{k}'] = sum(1 for _, r in rows if r.get('fallback') == k)
    m['fallback_fraction'] = float(1.0 - m['fallback_none'] / len(rows))
    # d_hat at the end of the run: the median over the steady window, not the last tick's value, which the stop
    # can reach (the observer node stops first; a fresh-clone run's last 7 ticks drifted from -1.9613 to -2.2038
    # m/s^2 while their median over the window stayed -1.9613)
    d_steady = np.array([[r['d_x'], r['d_y'], r['d_z']] for (_, r), s in zip(ok_rows, steady) if s], dtype=float)
    m.update({f'd_hat_final_{ax}': _f(np.median(d_steady[:, i])) for i, ax in enumerate('xyz')})
    truth = msgs.get(iface.TRUE_DISTURBANCE, [])
    if truth:
        f = truth[-1][1].wrench
        m.update({'force_true_x': f.force.x, 'force_true_y': f.force.y, 'force_true_z': f.force.z,
                  'mass_true': f.torque.z})
    m.update(loop_timing(stamps, cp['control_period'], 'control'))
    m.update(loop_timing(np.array(sorted(odom), dtype=np.int64), pp['step_period'], 'plant'))
    m.update(observer_replay(cp, msgs, rows))
    m['message_counts'] = counts = message_counts(msgs)
    for topic_name, c in counts.items():
        m['message_count_' + topic_name.lstrip('/').replace('/', '_')] = c
    series = {'kind': 'multirotor', 't': t, 'pos': pos, 'ref': ref, 'window_start_s': w0,
              'd_hat': np.array([[r['d_x'], r['d_y'], r['d_z']] for _, r in ok_rows]), 'solve': solve}
    return m, series


def observer_replay(cp, msgs, rows):
    """Re-run the observer over the recorded samples; max |recorded - re-run| of d_hat [m/s^2]."""
    mode = cp['observer.mode']
    if mode == 'none':
        return {'observer_replay_max_abs_diff': None, 'observer_replay_compared': 0}
    loop = make_observer_loop(cp)
    mass, g = cp['model.mass'], attitude_model_from_params(cp).g
    odom = {stamp_ns(m): m for _, m in msgs.get(iface.ODOMETRY, [])}
    commands = {stamp_ns(m): tuple(m.position) for _, m in msgs.get(iface.COMMAND, [])}
    if mode == 'embedded':
        # the controller's ticks, in order; after a rejected tick the observer restarts (prev None)
        recorded, order, prev = {}, [], None
        for _, r in rows:
            if r.get('input_ok') != 'true':
                prev = None
                order.append((None, None))
                continue
            s = int(r['odom_stamp_ns'])
            recorded[s] = np.array([r['d_x'], r['d_y'], r['d_z']])
            order.append((s, prev))
            prev = s
    else:
        # the observer node's steps, with the command it says it integrated (/quad/observer/status)
        recorded = {stamp_ns(m): np.array([m.wrench.force.x, m.wrench.force.y, m.wrench.force.z]) / mass
                    for _, m in msgs.get(iface.FORCE_ESTIMATE, [])}
        used = {int(r['odom_stamp_ns']): (r['command_stamp_ns'] if isinstance(r.get('command_stamp_ns'), int) else None)
                for _, r in status_rows(msgs, iface.OBSERVER_STATUS)}
        order = [(s, used.get(s)) for s in sorted(recorded) if s in used]
    worst, compared = 0.0, 0
    for s, prev in order:
        if s is None or s not in odom:
            continue
        why, sample = odometry_sample(odom[s])
        if why is not None:
            return {'observer_replay_max_abs_diff': None, 'observer_replay_error': f'recorded sample {s}: {why}'}
        u = None
        if prev is not None and prev in commands and prev in odom:
            u = model_input(commands[prev], odometry_sample(odom[prev])[1], mass, g)
        res = loop.step(sample, u)
        worst = max(worst, float(np.max(np.abs(res.d_hat - recorded[s]))))
        compared += 1
    return {'observer_replay_max_abs_diff': worst if compared else None, 'observer_replay_compared': compared}


def suite_tables(reports, comparisons=None):
    rows = [(name, rep['metrics'], verdict_cell(rep)) for name, rep in runs_of_kind(reports, 'multirotor')]
    if not rows:
        return ''
    out = ['Multirotor (seed 002): position error against the reference [m], after window_start_s', '',
           '| run | MPC (N) | observer | steady offset | x / y / z | tracking RMS | solve p50 / p99 [ms] | fallbacks | '
           'checks |', '|---|---|---|---|---|---|---|---|---|']
    for name, m, ok in rows:
        sp = [m.get('solve_time_p50_s'), m.get('solve_time_p99_s')]
        out.append(f"| {name} | {m.get('controller')} ({m.get('horizon')}) | {m.get('observer')} | "
                   f"{_e(m.get('steady_offset_m'))} | "
                   f"{_e(m.get('steady_offset_x'))} / {_e(m.get('steady_offset_y'))} / {_e(m.get('steady_offset_z'))} | "
                   f"{_e(m.get('tracking_rms_m'))} | "
                   + ' / '.join('-' if v is None else f'{1e3 * v:.2f}' for v in sp)
                   + f" | {_e(m.get('fallback_fraction'), 2)} | {ok} |")
    return '\n'.join(out) + '\n'


class MultirotorReplayError(RuntimeError):
    """The run cannot be re-run for that node."""


def _replay(params, msgs, node, what_if):
    """Re-run the observer of `node` (mpc_controller: its embedded one; multirotor_observer: the node, with its own
    section, which the scenario shares from the controller's) over its recorded steps."""
    ctrl = flat_params(params, 'mpc_controller', MPC_PARAMS)
    mode = ctrl['observer.mode']
    if mode == 'none':
        raise MultirotorReplayError('this run had no observer (observer.mode none): nothing to re-run')
    if node == 'multirotor_observer' and mode != 'node':
        raise MultirotorReplayError('this run had no multirotor_observer node (observer.mode embedded): re-run --node '
                                    'mpc_controller')
    if node == 'mpc_controller' and mode == 'node':
        raise MultirotorReplayError('this run used observer.mode node: re-run --node multirotor_observer (the '
                                    'controller has no observer of its own; its MPC is not re-run: solves cut by a '
                                    'wall-clock budget)')
    own = flat_params(params, node, MPC_PARAMS)
    out = observer_replay({**own, 'observer.mode': mode}, msgs, status_rows(msgs))
    if out.get('observer_replay_error'):
        raise MultirotorReplayError(out['observer_replay_error'])
    rep = {'compared': out['observer_replay_compared'], 'max_abs_diff': out['observer_replay_max_abs_diff'],
           'deterministic': True}
    rep['summary'] = (f'{node} (observer {mode}; the MPC is not re-run): {rep["compared"]} estimates re-run, max '
                      f'|recorded - re-run| = {rep["max_abs_diff"]:.3g} m/s^2' +
                      (' with the changed parameters (no ground truth of d in the nominal model is recorded: the '
                       'difference is the what-if)' if what_if else ' (deterministic: 0 expected)'))
    return rep


def replay_mpc_controller(run_dir, params, msgs, what_if):
    return _replay(params, msgs, 'mpc_controller', what_if)


def replay_multirotor_observer(run_dir, params, msgs, what_if):
    return _replay(params, msgs, 'multirotor_observer', what_if)
