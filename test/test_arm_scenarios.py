"""End to end, seed 001: the scenario runner starts the arm plant, the C-NRIC controller and the recorder as
real processes over DDS; every run's report must pass (free motion, Experiment 1 wall, Experiment 2 egg, NRIC
vs C-NRIC: the checks of the scenario files, with their measured values and margins) and the wall comparisons
must hold. The plant runs in lockstep with the controller on simulated time, so each run lasts a fixed
simulated duration whatever this machine's speed: shorter than the suite's 14 s (CI time), long enough for
the contact of each experiment. The 2 kHz wall-clock timing is printed, not asserted (README)."""
from pathlib import Path

import pytest

from scenario_helpers import assert_comparisons_pass, assert_passed, run_all

SIM_S = {'arm_free_cnric': 6.0, 'arm_obstacle_nric': 8.0, 'arm_obstacle_cnric': 8.0, 'arm_egg_nric': 7.0,
         'arm_egg_cnric': 7.0}


@pytest.fixture(scope='module')
def runs(tmp_path_factory):
    out = tmp_path_factory.mktemp('arm')
    return run_all(list(SIM_S), out, plots=('arm_obstacle_cnric',),
                   job_kw={name: {'sim_duration': s} for name, s in SIM_S.items()})


@pytest.mark.parametrize('name', sorted(SIM_S))
def test_arm_run_passes_its_checks(runs, name):
    assert_passed(name, runs[name])
    m = runs[name]['metrics']
    assert m['replay_compared'] > 0.9 * SIM_S[name] * 2000          # every tick re-run offline


def test_experiment1_cnric_vs_nric(runs):
    # C-NRIC presses the wall with less force and less tau_a than NRIC (scenario file: ratios)
    assert_comparisons_pass(runs, {'arm_obstacle_cnric': 2})
    assert (Path(runs['arm_obstacle_cnric']['run_dir']) / 'plots' / 'cnric_joints.png').is_file()


def test_replay_cli_reproduces_the_cnric_controller(runs):
    """python -m dob_control_ros.replay --node arm_controller re-runs the C-NRIC node through its loop object
    (QP warm-started tick by tick as in the node) and reproduces tau_c, tau_a, e_nr, G^T mu* and the command
    within the scenario files' 1e-6 (ProxSuite: ~3e-9 measured)."""
    import subprocess
    import sys
    p = subprocess.run([sys.executable, '-m', 'dob_control_ros.replay', runs['arm_egg_cnric']['run_dir'], '--node',
                        'arm_controller', '--tol', '1e-6'], capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stdout + p.stderr
    assert 'ticks re-run' in p.stdout
