#!/usr/bin/env python3
"""How a measurement delay moves the PHANToM's Table 2 (seed 003) toward the paper's values (issue 15): the
el_phantom_hw_ndob and el_phantom_hw_nodob scenarios (the Omni's encoders, differentiator and DAC) with
sensor.delay_samples = d for each d asked, run by the scenario runner (lockstep, so each run is deterministic), and
the tracking RMS per joint printed beside the paper's, with the no-DOB / NDOB ratio. Prints figures, asserts nothing.

    .venv/bin/python benchmarks/bench_phantom_delay.py [--delays 0 1 2 3 5] [--bags-dir DIR]

Each run is 18 s simulated (~30 s here). The scenario files it writes go to a temporary folder and name their
base, so the runs are exactly the hardware scenarios plus the delay.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))

from dob_control_ros.systems.euler_lagrange.checks import PAPER_TABLE2, PAPER_TABLE3  # noqa: E402

OBSERVERS = ('nodob', 'ndob')
SCENARIO = """scenario_runner:
  ros__parameters:
    base: el_phantom_hw_{obs}.yaml
    description: "el_phantom_hw_{obs} with a measurement delay of {d} samples (benchmarks/bench_phantom_delay.py)"
phantom_plant:
  ros__parameters:
    sensor:
      delay_samples: {d}
"""


def run(path, bags_dir):
    """The report of the run this call made (the runner exits 1 for a run that misses its checks: still a run)."""
    stem = os.path.splitext(os.path.basename(path))[0]
    before = set(os.listdir(bags_dir))
    out = subprocess.run([sys.executable, '-m', 'dob_control_ros.runner', 'run', path, '--no-plots', '--bags-dir',
                          bags_dir], capture_output=True, text=True, check=False, timeout=600)
    new = sorted(d for d in set(os.listdir(bags_dir)) - before if d.startswith(stem + '_'))
    report = os.path.join(bags_dir, new[-1], 'report.json') if new else None
    if report is None or not os.path.isfile(report):
        raise SystemExit(f'{stem}: the runner wrote no report (exit {out.returncode}):\n{out.stderr[-2000:]}')
    with open(report) as f:
        return json.load(f)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--delays', type=int, nargs='+', default=[0, 1, 2, 3, 5])
    ap.add_argument('--bags-dir', default=None, help='where the runs go (default: a temporary folder)')
    args = ap.parse_args(argv)
    work = tempfile.mkdtemp(prefix='phantom_delay_')
    bags = args.bags_dir or os.path.join(work, 'bags')
    os.makedirs(bags, exist_ok=True)
    rows = {}
    for d in args.delays:
        for obs in OBSERVERS:
            path = os.path.join(work, f'el_phantom_hw_{obs}_delay{d}.yaml')
            with open(path, 'w') as f:
                f.write(SCENARIO.format(obs=obs, d=d))
            rep = run(path, bags)
            rows[(d, obs)] = (rep['verdict'], rep['metrics'])
            print(f'  ran {obs} with delay {d}: {rep["verdict"]}', flush=True)
    paper = {obs: PAPER_TABLE2.get(key) for obs, key in (('nodob', 'none'), ('ndob', 'ndob'))}
    print('\n| delay [ms] | no DOB joint 1 / 3 [rad] | NDOB joint 1 / 3 [rad] | ratio joint 1 / 3 | NDOB est. error '
          'joint 1 / 3 [N m] | verdicts |')
    print('|---|---|---|---|---|---|')
    for d in args.delays:
        (vn, mn), (vd, md) = rows[(d, 'nodob')], rows[(d, 'ndob')]
        r = [mn[f'tracking_rms_joint{j}'] / md[f'tracking_rms_joint{j}'] for j in (1, 3)]
        print(f"| {d} | {mn['tracking_rms_joint1']:.2e} / {mn['tracking_rms_joint3']:.2e} | "
              f"{md['tracking_rms_joint1']:.2e} / {md['tracking_rms_joint3']:.2e} | {r[0]:.1f}x / {r[1]:.1f}x | "
              f"{md['estimation_rms_joint1']:.2e} / {md['estimation_rms_joint3']:.2e} | {vn} / {vd} |")
    pn, pd = paper['nodob'], paper['ndob']
    pe = PAPER_TABLE3['ndob']
    print(f"| paper | {pn['joint1']:.2e} / {pn['joint3']:.2e} | {pd['joint1']:.2e} / {pd['joint3']:.2e} | "
          f"{pn['joint1'] / pd['joint1']:.1f}x / {pn['joint3'] / pd['joint3']:.1f}x | "
          f"{pe['joint1']:.2e} / {pe['joint3']:.2e} | |")
    print(f'\nruns in {bags} (a FAILED verdict: the hardware scenario\'s own limits, measured without a delay)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
