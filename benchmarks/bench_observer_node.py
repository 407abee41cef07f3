"""The WMR disturbance observer as its own node vs embedded in the controller, on the same scenario.

    .venv/bin/python benchmarks/bench_observer_node.py [--runs 3] [--bags-dir /tmp/observer_bench]

Runs wmr_dob2_harmonic_n80 (embedded) and wmr_dob2_harmonic_n80_observer_node (node), alternating, and prints
per run: the verdict, tracking RMS, estimation RMS / amplitude, when the estimate reached the bag after the
odometry stamp it answers (p50/p99: the observer node's extra hop; the odometry's own for reference), and the
age of the odometry sample when the controller used it (p50: dominated by the phase of the two timers)."""
import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from dob_control_ros.bag.run import read_run  # noqa: E402
from dob_control_ros.evaluation.metrics import stamp_ns  # noqa: E402
from dob_control_ros.runner import run_scenario  # noqa: E402
from dob_control_ros.systems.wheeled_robot import interface as wi  # noqa: E402
from dob_control_ros.systems.wheeled_robot.observer_replay import status_dicts  # noqa: E402


def arrival_ms(items):
    d = np.array([(lt - stamp_ns(m)) * 1e-6 for lt, m in items])
    return (float(np.percentile(d, 50)), float(np.percentile(d, 99))) if d.size else (None, None)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--runs', type=int, default=3)
    ap.add_argument('--bags-dir', default='/tmp/observer_bench')
    a = ap.parse_args(argv)
    rows = []
    for _ in range(a.runs):
        for mode, name in (('embedded', 'wmr_dob2_harmonic_n80'), ('node', 'wmr_dob2_harmonic_n80_observer_node')):
            r = run_scenario(name, bags_dir=a.bags_dir, quiet=True, plots=False)
            msgs = read_run(r['run_dir'])
            ages = [float(s['odom_age_s']) * 1e3 for _, s in status_dicts(msgs[wi.MPC_STATUS]) if 'odom_age_s' in s]
            row = {'mode': mode, 'passed': r['passed'], 'tracking_rms_m': r['metrics']['tracking_rms_m'],
                   'estimation_rms_ratio': r['metrics']['estimation_rms_ratio'],
                   'estimate_arrival_ms_p50_p99': arrival_ms(msgs.get(wi.OBSERVER_ESTIMATE, [])),
                   'odometry_arrival_ms_p50_p99': arrival_ms(msgs.get(wi.ROBOT_ODOM, [])),
                   'odometry_age_when_used_ms_p50': float(np.percentile(ages, 50))}
            rows.append(row)
            print(json.dumps(row), flush=True)
    for mode in ('embedded', 'node'):
        t = [r['tracking_rms_m'] for r in rows if r['mode'] == mode]
        print(f'{mode:9s} tracking RMS mean {np.mean(t):.4g} m over {len(t)} runs')
    ratio = (np.mean([r['tracking_rms_m'] for r in rows if r['mode'] == 'node'])
             / np.mean([r['tracking_rms_m'] for r in rows if r['mode'] == 'embedded']))
    print(f'node / embedded tracking RMS: {ratio:.2f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
