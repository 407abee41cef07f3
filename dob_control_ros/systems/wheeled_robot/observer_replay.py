"""Deterministic offline replay of the wheeled-robot disturbance observer (seed 000).

The replay re-runs the observer over the inputs the controller recorded and compares its
output with the estimates the controller published. Because it performs the same float
operations in the same order, a correct recording is reproduced to the last bit (in
practice ``max_abs_diff == 0.0``; the scenario threshold is ~1e-9). This does not depend on
wall-clock luck, which is why it is the strongest check a loaded CI machine can run.

CONTRACT (the DRMPC controller node follows exactly this per-tick protocol)
===========================================================================
Construction, once, from the node's parameters (``drmpc_controller`` in params.yaml)::

    observer = make_wmr_observer(observer.type, control_period, observer.dob1_gain,
                                 observer.dob2_frequencies, observer.dob2_poles)
    previous = None          # "previous estimate state", see below
    prev_xi = prev_cmd = None

At every control tick k (status ``tick`` = k, one DiagnosticStatus per tick on
/controller/mpc_status, keys in ``interface.MPC_STATUS_KEYS``):

1. ``xi = odom_to_xi(odom)`` of the /robot/odom sample used this tick; its header stamp is
   the status key ``odom_stamp_ns`` (int ns). ``odom_to_xi`` below is THE conversion
   (x, y from pose.pose.position, yaw = atan2(2(w z + x y), 1 - 2(y^2 + z^2)) with
   ``math.atan2``); the node imports it from here so both use identical arithmetic.
2. ``observer_event`` is one of
     * ``'reset'``:   ``observer.reset(xi, previous)``, then
                      ``d_hat = observer.estimate(xi)``. (DOB1: ``reset(xi, 0.0 if previous is
                      None else previous)``; DOB2: ``reset(xi, previous)``, None on the first
                      reset = zero state; none: ``reset(xi)``.)
     * ``'advance'``: ``observer.advance(prev_xi, u, observer_dt)`` with u = (observer_u_v,
       observer_u_w) when the status has them (observer.input = measured), else prev_cmd, and the
       tick's xi as xi_next; then
                      ``d_hat = observer.estimate(xi)``; ``observer_dt`` (status key, float s)
                      is the dt actually used (the node computes it from the odom stamps).
     * ``'none'``:    no observer call, no estimate this tick (e.g. input rejected).
   After a 'reset' or 'advance': ``previous = observer.estimate_state(xi)`` (DOB1: the scalar
   estimate; DOB2: ``observer.estimate_state(xi)`` vector, i.e. the previous estimate state
   that a later reset continues from; none: None), ``d_hat`` is written to the status key
   ``d_hat`` (``repr(float)``) and published on /controller/disturbance_estimate
   (twist.linear.x, header stamp = ``odom_stamp_ns``).
3. Every tick (any event): ``prev_xi = xi`` (None if that tick had no usable odometry),
   ``prev_cmd = (cmd_v, cmd_w)`` = the command executed this tick (status keys
   ``cmd_v``/``cmd_w``, also on /cmd_vel).

An 'advance' needs a previous reset and a usable ``prev_xi``/``prev_cmd``; a recording that
violates that is reported as not replayable (``ReplayError``).

The floats in mpc_status are ``repr()`` strings, so ``float(value)`` restores them exactly.
No rclpy in here: the offline tools run without ROS.
"""
import math

import numpy as np

from dob_control_ros.bag.run import RunInputError, load_params, read_run
from dob_control_ros.evaluation.metrics import stamp_ns
from dob_control_ros.evaluation.params import flatten_dotted, node_params, parse_float
from dob_control_ros.models.unicycle import yaw_from_quaternion
from dob_control_ros.systems.wheeled_robot import interface as wi


class ReplayError(RuntimeError):
    """The recording cannot be replayed (missing data or a protocol violation)."""


# --------------------------------------------------------------------------- message helpers
def odom_to_xi(msg):
    """nav_msgs/Odometry -> xi = [x, y, yaw] (the conversion both node and replay use)."""
    p = msg.pose.pose.position
    q = msg.pose.pose.orientation
    return np.array([float(p.x), float(p.y),
                     yaw_from_quaternion(float(q.x), float(q.y), float(q.z), float(q.w))])


def status_dicts(items, name=wi.MPC_STATUS_NAME):
    """/controller/mpc_status messages -> list of (header_stamp_ns, {key: value_str})."""
    out = []
    for _, msg in items:
        statuses = list(msg.status)
        chosen = [s for s in statuses if s.name == name] or statuses[:1]
        for s in chosen:
            out.append((stamp_ns(msg), {kv.key: kv.value for kv in s.values}))
    return out


def sort_by_tick(statuses):
    def key(item):
        try:
            return int(item[1].get('tick'))
        except (TypeError, ValueError):
            return math.inf
    return sorted(statuses, key=key)  # stable: recording order for ties / missing ticks


# --------------------------------------------------------------------------- observer protocol
def observer_from_params(controller_params):
    """(kind, observer) as the node builds it: the recorded drmpc_controller parameters over the node's
    declared defaults (schema.DRMPC_PARAMS), so that a scenario that leaves a parameter out replays with the
    value the node used."""
    from dob_control_ros.observers.wmr_dob import make_wmr_observer
    from dob_control_ros.systems.wheeled_robot.schema import DRMPC_PARAMS
    p = flatten_dotted(controller_params, out={q.name: q.default for q in DRMPC_PARAMS})
    kind = p['observer.type']
    try:
        return kind, make_wmr_observer(kind, float(p['control_period']), dob1_gain=p['observer.dob1_gain'],
                                       dob2_frequencies=p['observer.dob2_frequencies'],
                                       dob2_poles=p['observer.dob2_poles'])
    except (TypeError, ValueError) as exc:
        raise ReplayError(f'observer parameters invalid: {exc}') from exc


def replay_messages(msgs, params):
    """Replay over already-loaded messages ({topic: [(log_ns, msg)]}) and the params dict."""
    kind, observer = observer_from_params(node_params(params, 'drmpc_controller'))
    statuses = sort_by_tick(status_dicts(msgs.get(wi.MPC_STATUS, [])))
    if not statuses:
        raise ReplayError(f'no {wi.MPC_STATUS} messages')
    odom = {}
    for _, m in msgs.get(wi.ROBOT_ODOM, []):
        odom.setdefault(stamp_ns(m), m)
    topic_est = {}
    for _, m in msgs.get(wi.DISTURBANCE_ESTIMATE, []):
        topic_est.setdefault(stamp_ns(m), []).append(float(m.twist.linear.x))

    stamps, ticks, recorded, replayed, recorded_topic = [], [], [], [], []
    previous = None
    prev_xi = prev_cmd = None
    was_reset = False
    for _, st in statuses:
        event = st.get('observer_event', 'none')
        xi = None
        try:
            ostamp = int(st.get('odom_stamp_ns'))
        except (TypeError, ValueError):
            ostamp = None
        if ostamp is not None and ostamp in odom:
            xi = odom_to_xi(odom[ostamp])
        if event in ('reset', 'advance'):
            if xi is None:
                raise ReplayError(f"tick {st.get('tick')}: /robot/odom sample with stamp "
                                  f'{ostamp} not in the bag')
            if event == 'reset':
                observer.reset(xi, previous)
                was_reset = True
            else:
                if not was_reset:
                    raise ReplayError(f"tick {st.get('tick')}: 'advance' before any 'reset'")
                if prev_xi is None or prev_cmd is None:
                    raise ReplayError(f"tick {st.get('tick')}: 'advance' without a previous "
                                      'state/command')
                try:
                    dt = parse_float(st['observer_dt'])
                except (KeyError, ValueError) as exc:
                    raise ReplayError(f"tick {st.get('tick')}: bad observer_dt") from exc
                u = prev_cmd
                if 'observer_u_v' in st:  # observer.input = measured: the input the node used
                    u = (parse_float(st['observer_u_v']), parse_float(st['observer_u_w']))
                observer.advance(prev_xi, u, dt, xi)
            d_hat = float(observer.estimate(xi))
            previous = observer.estimate_state(xi)
            try:
                rec = parse_float(st['d_hat'])
            except (KeyError, ValueError):
                rec = math.nan
            stamps.append(ostamp)
            ticks.append(st.get('tick'))
            replayed.append(d_hat)
            recorded.append(rec)
            queue = topic_est.get(ostamp)
            recorded_topic.append(queue.pop(0) if queue else math.nan)
        elif event != 'none':
            raise ReplayError(f"tick {st.get('tick')}: unknown observer_event '{event}'")
        prev_xi = xi
        try:
            prev_cmd = (parse_float(st['cmd_v']), parse_float(st['cmd_w']))
        except (KeyError, ValueError):
            prev_cmd = None

    if not replayed:
        raise ReplayError('no tick produced an estimate (no reset/advance events)')
    replayed_a = np.asarray(replayed)
    rec_a = np.asarray(recorded)
    top_a = np.asarray(recorded_topic)
    diff_status = np.abs(rec_a - replayed_a)
    diff_topic = np.abs(top_a - replayed_a)
    missing_topic = int(np.count_nonzero(np.isnan(top_a)))

    def worst(diff):
        # a NaN on either side is a mismatch, not a value to skip
        return math.inf if not np.all(np.isfinite(diff)) else float(np.max(diff))

    d_s = worst(diff_status)
    d_t = worst(diff_topic)
    return {
        'observer_type': kind,
        'stamps_ns': [int(s) for s in stamps],
        'ticks': ticks,
        'recorded': rec_a.tolist(),
        'recorded_topic': top_a.tolist(),
        'replayed': replayed_a.tolist(),
        'max_abs_diff_status': d_s,
        'max_abs_diff_topic': d_t,
        'missing_topic_estimates': missing_topic,
        'max_abs_diff': max(d_s, d_t),
    }


def replay_wmr_observer(run_dir):
    """Replay the run's observer; returns dict(stamps_ns, recorded, replayed, max_abs_diff, ...).

    ``recorded`` is the mpc_status 'd_hat', ``recorded_topic`` the /controller/disturbance_estimate
    value at the same stamp (NaN if missing); ``max_abs_diff`` is the worst of both comparisons
    (inf if anything is missing or non-finite). Raises ReplayError / RunInputError.
    """
    params = load_params(run_dir)
    msgs = read_run(run_dir, topics=[wi.MPC_STATUS, wi.ROBOT_ODOM, wi.DISTURBANCE_ESTIMATE])
    return replay_messages(msgs, params)


def main(argv=None):
    """CLI: re-run the recorded run's observer offline and compare with what the node estimated.

        python -m dob_control_ros.systems.wheeled_robot.observer_replay bags/<run> [--csv out.csv]

    Exit 0 if the replay reproduces the recorded estimates within --tol, 1 if not, 2 if the run
    cannot be replayed.
    """
    import argparse
    ap = argparse.ArgumentParser(prog='observer_replay', description=main.__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('run_dir')
    ap.add_argument('--tol', type=float, default=1e-9)
    ap.add_argument('--csv', help='write stamp_ns, recorded, replayed per tick')
    a = ap.parse_args(argv)
    try:
        rep = replay_wmr_observer(a.run_dir)
    except (ReplayError, RunInputError, OSError) as exc:
        print(f'cannot replay {a.run_dir}: {exc}')
        return 2
    if a.csv:
        with open(a.csv, 'w') as f:
            f.write('stamp_ns,recorded,replayed\n')
            for s, r, p in zip(rep['stamps_ns'], rep['recorded'], rep['replayed']):
                f.write(f'{s},{r!r},{p!r}\n')
    ok = rep['max_abs_diff'] <= a.tol
    print(f"{rep['observer_type']}: {len(rep['replayed'])} estimates replayed, max |recorded - replayed| = "
          f"{rep['max_abs_diff']:.3g} ({'reproduced' if ok else 'NOT reproduced'}, tol {a.tol:g})")
    return 0 if ok else 1


if __name__ == '__main__':
    import sys
    sys.exit(main())
