"""Re-runs of the wheeled robot's nodes on a recorded bag (``python -m dob_control_ros.replay``), through
their loop objects (loops.WmrObserverLoop; observer_replay.py feeds the recorded samples).

drmpc_controller: its embedded observer is re-run (deterministic: bit-identical, max difference 0.0). Its
    MPC is not: every solve is warm-started from the previous tick and cut by a wall-clock time budget, so a
    re-run cannot reproduce the recorded plans; the recorded commands are the input the observer sees.
wmr_observer: the observer node, re-run over its own recorded steps (deterministic, 0.0).
With changed parameters, both are scored against the plant's true disturbance (/robot/true_disturbance, the
same stamps as the odometry): the RMS estimation error from the checks' window start on, recorded and
re-run, on the recorded trajectory."""
import math

import numpy as np

from dob_control_ros.evaluation.checks import checks_config
from dob_control_ros.evaluation.metrics import stamp_ns
from dob_control_ros.evaluation.params import flatten_dotted, node_params
from dob_control_ros.systems.wheeled_robot import interface as wi
from dob_control_ros.systems.wheeled_robot.observer_replay import ReplayError, replay_messages, replay_observer_node


def _score(msgs, params, stamps, values):
    """RMS of estimate - true d_v over the samples from window_start_s (checks) on; None without truth."""
    truth = {stamp_ns(m): float(m.twist.linear.x) for _, m in msgs.get(wi.TRUE_DISTURBANCE, [])}
    if not truth or not stamps:
        return None
    t0 = min(stamp_ns(m) for _, m in msgs.get(wi.ROBOT_ODOM, [])) if msgs.get(wi.ROBOT_ODOM) else min(stamps)
    w0 = float(checks_config(params).get('window_start_s', 0.0) or 0.0)
    err = [v - truth[s] for s, v in zip(stamps, values) if s in truth and (s - t0) * 1e-9 >= w0
           and math.isfinite(v)]
    return float(np.sqrt(np.mean(np.square(err)))) if err else None


def _report(rep, msgs, params, what_if, what):
    out = {'compared': len(rep['replayed']), 'max_abs_diff': rep['max_abs_diff'], 'deterministic': True,
           'observer_type': rep['observer_type']}
    if what_if:
        out['estimation_rms_recorded'] = _score(msgs, params, rep['stamps_ns'], rep['recorded'])
        out['estimation_rms_rerun'] = _score(msgs, params, rep['stamps_ns'], rep['replayed'])
        out['summary'] = (f"{what}: {out['compared']} estimates re-run with changed parameters; RMS estimation "
                          f"error vs the true disturbance: recorded {out['estimation_rms_recorded']:.4g} m/s, "
                          f"re-run {out['estimation_rms_rerun']:.4g} m/s (max |re-run - recorded| "
                          f"{rep['max_abs_diff']:.3g})")
    else:
        out['summary'] = (f"{what}: {out['compared']} estimates re-run, max |recorded - re-run| = "
                          f"{rep['max_abs_diff']:.3g} (deterministic: 0 expected)")
    return out


def replay_drmpc_controller(run_dir, params, msgs, what_if):
    if flatten_dotted(node_params(params, 'drmpc_controller')).get('observer.mode') == 'node':
        raise ReplayError('this run used observer.mode node: re-run --node wmr_observer (the controller has no '
                          'observer of its own; its MPC is not re-run, see systems/wheeled_robot/replays.py)')
    out = _report(replay_messages(msgs, params), msgs, params, what_if,
                  'drmpc_controller (embedded observer; the MPC is not re-run: warm-started, time-budgeted solves)')
    out['not_rerun'] = 'MPC'
    return out


def replay_wmr_observer(run_dir, params, msgs, what_if):
    if flatten_dotted(node_params(params, 'drmpc_controller')).get('observer.mode', 'embedded') != 'node':
        raise ReplayError('this run had no wmr_observer node (observer.mode embedded): re-run --node drmpc_controller')
    return _report(replay_observer_node(msgs, params), msgs, params, what_if, 'wmr_observer')
