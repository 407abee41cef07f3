"""Deterministic offline replay of the wheeled-robot disturbance observer (seed 000).

The replay re-runs the observer over the inputs the controller recorded and compares its
output with the estimates the controller published. Because it performs the same float
operations in the same order, a correct recording is reproduced to the last bit (in
practice ``max_abs_diff == 0.0``; the scenario threshold is ~1e-9). This does not depend on
wall-clock luck, which is why it is the strongest check a loaded CI machine can run.

What is re-run: the node's own loop object, ``loops.WmrObserverLoop``, built from the run's
``drmpc_controller`` parameters (over the schema's defaults) and stepped with one ``ObserverSample``
per control tick that ran the observer. The recording says what the node fed it, per tick (status
``tick`` = k on /controller/mpc_status, keys in ``interface.MPC_STATUS_KEYS``):

* ``observer_event``: 'reset' (a restart from the last estimate: the first tick, or input back after a
  rejection), 'advance', or 'none' (input rejected: no step, no estimate);
* ``odom_stamp_ns``: the /robot/odom sample used (its pose is xi, ``loops.odom_to_xi``);
* the input: ``observer_u_v``/``observer_u_w`` when the node measured it (observer.input = measured),
  else the previous tick's command (``cmd_v``/``cmd_w``);
* ``observer_dt``: the interval the node advanced over (checked against the stamps' interval);
* ``d_hat``: the estimate, also published on /controller/disturbance_estimate (stamp = odom stamp).

The floats in mpc_status are ``repr()`` strings, so ``float(value)`` restores them exactly.
No rclpy in here: the offline tools run without ROS.
"""
import math

import numpy as np

from dob_control_ros.bag.run import RunInputError, load_params, read_run
from dob_control_ros.evaluation.metrics import stamp_ns
from dob_control_ros.evaluation.params import flatten_dotted, node_params, parse_float
from dob_control_ros.systems.wheeled_robot import interface as wi
from dob_control_ros.systems.wheeled_robot.loops import ObserverSample, WmrObserverLoop, odom_to_xi


class ReplayError(RuntimeError):
    """The recording cannot be replayed (missing data or a protocol violation)."""


# --------------------------------------------------------------------------- message helpers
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
    """(kind, WmrObserverLoop) as the node builds it: the recorded drmpc_controller parameters over the node's
    declared defaults (schema.DRMPC_PARAMS), so that a scenario that leaves a parameter out replays with the
    value the node used."""
    from dob_control_ros.systems.wheeled_robot.schema import DRMPC_PARAMS
    p = flatten_dotted(controller_params, out={q.name: q.default for q in DRMPC_PARAMS})
    try:
        return p['observer.type'], WmrObserverLoop.from_params(p)
    except (TypeError, ValueError) as exc:
        raise ReplayError(f'observer parameters invalid: {exc}') from exc


def replay_observer_node(msgs, params):
    """observer.mode node: re-run the wmr_observer node's loop over its recorded steps (/observer/status:
    event, input; the pose from /robot/odom) and compare with its published estimates; then check that every
    controller tick used the observer's estimate of the sample it names. Same result keys as replay_messages."""
    from dob_control_ros.systems.wheeled_robot.schema import OBSERVER_PARAMS
    p = flatten_dotted(node_params(params, 'wmr_observer'), out={q.name: q.default for q in OBSERVER_PARAMS})
    try:
        loop = WmrObserverLoop.from_params(p)
    except (TypeError, ValueError) as exc:
        raise ReplayError(f'wmr_observer parameters invalid: {exc}') from exc
    steps = sorted(status_dicts(msgs.get(wi.OBSERVER_STATUS, []), wi.OBSERVER_STATUS_NAME),
                   key=lambda s: int(s[1].get('step', 0)))
    if not steps:
        raise ReplayError(f'no {wi.OBSERVER_STATUS} messages')
    if steps[0][1].get('event') != 'reset' or int(steps[0][1].get('step', 0)) != 1:
        raise ReplayError(f"the recording of the observer starts at step {steps[0][1].get('step')} "
                          f"({steps[0][1].get('event')}), not at its first reset: its state is unknown")
    odom = {}
    for _, m in msgs.get(wi.ROBOT_ODOM, []):
        odom.setdefault(stamp_ns(m), m)
    published = {stamp_ns(m): float(m.twist.linear.x) for _, m in msgs.get(wi.OBSERVER_ESTIMATE, [])}
    stamps, recorded, replayed, recorded_topic = [], [], [], []
    for _, st in steps:
        stamp = int(st['odom_stamp_ns'])
        if stamp not in odom:
            raise ReplayError(f"observer step {st.get('step')}: /robot/odom sample {stamp} not in the bag")
        u = (parse_float(st['u_v']), parse_float(st['u_w']))
        res = loop.step(ObserverSample(stamp, tuple(odom_to_xi(odom[stamp])), u, restart=st['event'] == 'reset'))
        stamps.append(stamp)
        replayed.append(res.d_hat)
        recorded.append(parse_float(st['d_hat']))
        recorded_topic.append(published.get(stamp, math.nan))
    by_stamp = dict(zip(stamps, replayed))
    used = [(int(st['odom_stamp_ns']), parse_float(st['d_hat'])) for _, st in
            status_dicts(msgs.get(wi.MPC_STATUS, [])) if st.get('observer_event') == 'node']
    used_diff = [abs(by_stamp.get(s, math.nan) - d) for s, d in used]
    return _summary(p['observer.type'], stamps, [None] * len(stamps), recorded, replayed, recorded_topic,
                    extra_diff=used_diff)


def replay_messages(msgs, params):
    """Replay over already-loaded messages ({topic: [(log_ns, msg)]}) and the params dict."""
    cp = node_params(params, 'drmpc_controller')
    if flatten_dotted(cp).get('observer.mode', 'embedded') == 'node':
        return replay_observer_node(msgs, params)
    kind, observer = observer_from_params(cp)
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
            u = None
            if event == 'advance':
                if not was_reset:
                    raise ReplayError(f"tick {st.get('tick')}: 'advance' before any 'reset'")
                if prev_xi is None or prev_cmd is None:
                    raise ReplayError(f"tick {st.get('tick')}: 'advance' without a previous "
                                      'state/command')
                u = prev_cmd
                if 'observer_u_v' in st:  # observer.input = measured: the input the node used
                    u = (parse_float(st['observer_u_v']), parse_float(st['observer_u_w']))
            result = observer.step(ObserverSample(ostamp, xi, u, restart=event == 'reset'))
            was_reset = True
            try:
                if event == 'advance' and parse_float(st['observer_dt']) != result.dt:
                    raise ReplayError(f"tick {st.get('tick')}: the node advanced over {st['observer_dt']} s, "
                                      f'the stamps give {result.dt!r} s')
            except (KeyError, ValueError) as exc:
                raise ReplayError(f"tick {st.get('tick')}: bad observer_dt") from exc
            try:
                rec = parse_float(st['d_hat'])
            except (KeyError, ValueError):
                rec = math.nan
            stamps.append(ostamp)
            ticks.append(st.get('tick'))
            replayed.append(result.d_hat)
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

    return _summary(kind, stamps, ticks, recorded, replayed, recorded_topic)


def _summary(kind, stamps, ticks, recorded, replayed, recorded_topic, extra_diff=()):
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
        diff = np.asarray(diff, dtype=float)
        return 0.0 if not diff.size else math.inf if not np.all(np.isfinite(diff)) else float(np.max(diff))

    d_s = worst(diff_status)
    d_t = worst(diff_topic)
    d_u = worst(extra_diff)
    return {
        'observer_type': kind,
        'stamps_ns': [int(s) for s in stamps],
        'ticks': ticks,
        'recorded': rec_a.tolist(),
        'recorded_topic': top_a.tolist(),
        'replayed': replayed_a.tolist(),
        'max_abs_diff_status': d_s,
        'max_abs_diff_topic': d_t,
        'max_abs_diff_used': d_u,
        'missing_topic_estimates': missing_topic,
        'max_abs_diff': max(d_s, d_t, d_u),
    }


def replay_wmr_observer(run_dir):
    """Replay the run's observer; returns dict(stamps_ns, recorded, replayed, max_abs_diff, ...).

    ``recorded`` is the mpc_status 'd_hat', ``recorded_topic`` the /controller/disturbance_estimate
    value at the same stamp (NaN if missing); ``max_abs_diff`` is the worst of both comparisons
    (inf if anything is missing or non-finite). Raises ReplayError / RunInputError.
    """
    params = load_params(run_dir)
    msgs = read_run(run_dir, topics=[wi.MPC_STATUS, wi.ROBOT_ODOM, wi.DISTURBANCE_ESTIMATE, wi.OBSERVER_STATUS,
                                     wi.OBSERVER_ESTIMATE])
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
