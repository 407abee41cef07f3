"""Re-run a node of a recorded run on its bag, through the node's own loop object, and compare.

    python -m dob_control_ros.replay bags/<run> --node drmpc_controller
    python -m dob_control_ros.replay bags/<run> --node wmr_observer --set observer.dob2_poles='[-4, -4.5, -5, -5.5]'
    python -m dob_control_ros.replay bags/<run> --list

Without --set the re-run must reproduce what the node recorded: the report gives the largest difference
(0.0 where the node is deterministic; each system's replay says what it re-runs and what it cannot). With
--set key=value (a value in YAML: numbers, lists) the node's parameters are changed first and the re-run is
scored against the recorded ground truth where the system records one (the plant's true disturbance): a
what-if on a real recording. The recording is open loop for the re-run: the states are those the original
controller produced, so a changed observer is scored on the same trajectory.

Exit codes: 0 reproduced (or a what-if scored), 1 not reproduced, 2 the run or the node cannot be re-run.
No rclpy in here: the re-run runs without ROS. The replays are found through the registry (System.replays).
"""
import argparse
import json
import sys

import yaml

from dob_control_ros import systems
from dob_control_ros.bag.run import RunInputError, load_params, read_run
from dob_control_ros.evaluation.params import system_of
from dob_control_ros.evaluation.metrics import json_clean
from dob_control_ros.params import nearest


class ReplayUnavailable(RuntimeError):
    """The node cannot be re-run on this recording (not replayable, or no replay for it)."""


def replays_of(params):
    """{node name: 'module:function'} of the run's system."""
    system, _ = systems.scenario_kind(system_of(params))
    return dict(system.replays)


def parse_sets(pairs):
    """['key=value', ...] -> {key: YAML value}."""
    out = {}
    for pair in pairs or ():
        key, sep, value = pair.partition('=')
        if not sep or not key.strip():
            raise ReplayUnavailable(f"--set {pair!r}: expected key=value")
        out[key.strip()] = yaml.safe_load(value)
    return out


def with_overrides(params, node, overrides):
    """A copy of the run's parameters with the node's dotted keys replaced (validated against its schema)."""
    import copy
    from dob_control_ros.evaluation.params import expand_dotted
    from dob_control_ros.runner.scenario import deep_merge
    schema = systems.parameter_schemas().get(node)
    if schema:
        declared = {p.name: p for p in systems.resolve(schema)}
        for key, value in overrides.items():
            if key not in declared:
                raise ReplayUnavailable(f"--set {key}: {node} has no such parameter{nearest(key, declared)}")
            declared[key].validate(value)
    out = copy.deepcopy(params)
    section = next((k for k in out if str(k).strip('/').split('/')[-1] == node), node)
    out.setdefault(section, {}).setdefault('ros__parameters', {})
    out[section]['ros__parameters'] = deep_merge(expand_dotted(out[section]['ros__parameters']),
                                                 expand_dotted(overrides))
    return out


def replay(run_dir, node, overrides=None):
    """The replay report of `node` on the run (a dict; see each system's replay function)."""
    params = load_params(run_dir)
    available = replays_of(params)
    if node not in available:
        raise ReplayUnavailable(f"no replay for node {node!r} in this run's system; replayable: "
                                f"{', '.join(sorted(available)) or 'none'}{nearest(node, available)}")
    run_params = with_overrides(params, node, overrides) if overrides else params
    try:
        report = systems.resolve(available[node])(run_dir, run_params, read_run(run_dir), bool(overrides))
    except RuntimeError as exc:       # a system's ReplayError: the recording cannot be re-run
        raise ReplayUnavailable(str(exc)) from None
    report.update(node=node, overrides=overrides or {})
    return report


def main(argv=None):
    ap = argparse.ArgumentParser(prog='replay', description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('run_dir')
    ap.add_argument('--node', help='the node to re-run (see --list)')
    ap.add_argument('--set', action='append', metavar='KEY=VALUE', help="change one of the node's parameters")
    ap.add_argument('--list', action='store_true', help="the nodes of this run's system that can be re-run")
    ap.add_argument('--tol', type=float, default=1e-9, help='largest difference counted as reproduced')
    ap.add_argument('--json', metavar='PATH', help='write the report')
    a = ap.parse_args(argv)
    try:
        if a.list or not a.node:
            for name in sorted(replays_of(load_params(a.run_dir))):
                print(name)
            return 0 if a.list else 2
        from dob_control_ros.params import ParameterError
        try:
            report = replay(a.run_dir, a.node, parse_sets(a.set))
        except ParameterError as exc:
            raise ReplayUnavailable(f'--set: {exc}') from None
    except (ReplayUnavailable, RunInputError, systems.UnknownSystemError) as exc:
        print(f'replay: error: {exc}', file=sys.stderr)
        return 2
    if a.json:
        with open(a.json, 'w') as f:
            json.dump(json_clean(report), f, indent=2)
    print(report['summary'])
    if report.get('overrides'):
        return 0
    return 0 if report['max_abs_diff'] is not None and report['max_abs_diff'] <= a.tol else 1


if __name__ == '__main__':
    sys.exit(main())
