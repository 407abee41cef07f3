"""End to end, seed 001: the scenario runner starts the arm plant, the C-NRIC controller and the
recorder as real processes over DDS; the assertions are on what the offline checks compute from the
bags (free motion, Experiment 1 wall, Experiment 2 egg, NRIC vs C-NRIC). Runs are shorter than the
README's (CI time). The plant runs in lockstep with the controller (simulated time), so a loaded machine
slows the run down but does not change its physics: the physics is asserted with the README's margins;
the 2 kHz timing is reported, not asserted beyond a floor (see README)."""
from pathlib import Path

import numpy as np
import pytest

from ros_harness import unique_domain_id
from dob_control_ros.runner import run_scenario

RUNS = {'arm_free_cnric': 10.0, 'arm_obstacle_nric': 14.0, 'arm_obstacle_cnric': 14.0, 'arm_egg_nric': 12.0,
        'arm_egg_cnric': 12.0}


@pytest.fixture(scope='module')
def runs(tmp_path_factory):
    out = tmp_path_factory.mktemp('arm')
    return {name: run_scenario(name, duration=d, bags_dir=out, plots=True, domain_id=unique_domain_id(), quiet=True)
            for name, d in RUNS.items()}


def _healthy(rep):
    m = rep['metrics']
    assert m['node_failures'] == 0, rep.get('node_failures')
    assert m['dropped_messages'] == 0
    assert all(code == 0 for code in rep['exit_codes'].values()), rep['exit_codes']
    assert m['input_rejections'] == 0 and m['qp_fallbacks'] == 0
    # The offline re-run of the controller over the recorded joint states reproduces it.
    assert m["replay_max_abs_diff"] is not None and m["replay_max_abs_diff"] <= 1e-6
    assert m['replay_compared'] > 3000
    assert m['control_rate_hz'] > 500.0        # 2 kHz nominal; README for what this machine sustains


def test_runs_are_healthy_and_replay_exactly(runs):
    for name, rep in runs.items():
        _healthy(rep)
    assert (Path(runs['arm_obstacle_cnric']['run_dir']) / 'plots' / 'cnric_joints.png').is_file()


def test_free_motion_tracks_within_1e3_rad_with_the_qp_inactive(runs):
    m = runs['arm_free_cnric']['metrics']
    for j in range(1, 7):
        assert m[f'tracking_rms_joint{j}'] < 1e-3, j
    assert m['gtmu_max_abs'] <= 1e-6               # mu* = 0 throughout (Fig. 5, free motion)
    assert m['e_nr_max_abs'] < 0.005


def test_experiment1_cnric_bounds_e_nr_and_contact_force(runs):
    nric = runs['arm_obstacle_nric']['metrics']
    cnric = runs['arm_obstacle_cnric']['metrics']
    assert cnric['contact_time_s'] > 0.5 and nric['contact_time_s'] > 0.5     # both were blocked
    # NRIC: e_nr and tau_a grow while blocked; C-NRIC keeps |e_nr| within 0.005 rad (+ 0.5 mrad, the
    # one-step prediction's error) and far lower force and tau_a.
    assert nric['e_nr_max_abs'] > 0.015
    assert cnric['e_nr_bound_excess_max'] <= 5e-4
    assert cnric['qp_active_fraction'] > 0.02
    assert nric['contact_force_peak_n'] / cnric['contact_force_peak_n'] >= 2.0
    assert nric['tau_a_peak'] / cnric['tau_a_peak'] >= 2.0
    assert cnric['contact_force_peak_n'] < 80.0


def test_experiment2_torque_limiting_spares_the_egg(runs):
    nric = runs['arm_egg_nric']['metrics']
    cnric = runs['arm_egg_cnric']['metrics']
    assert nric['contact_broken'] == 1                     # NRIC pushes through the 30 N crushing force
    assert cnric['contact_broken'] == 0 and cnric['contact_force_peak_n'] < 30.0
    assert cnric['contact_time_s'] > 0.3                   # it did press on the egg (~1 s in a 20 s run)
    assert cnric['tau_a_bound_excess_max'] <= 1.0          # N m; the QP bounds the predicted tau_a (config)
    assert cnric['phi_bound_excess_max'] <= 1e-6
    assert -1e-8 <= cnric['lambda_min'] and cnric['lambda_max'] <= 1.0 + 1e-8   # ProxSuite eps_abs 1e-9
    assert np.isfinite(cnric['solve_time_p99_s'])
