"""End to end, seed 003: the scenario runner starts the EL plants, controllers, operator/environment and the
recorder as real processes over DDS; every run's report must pass (the checks of its scenario file, with the
thresholds and measured values stated there) and the cross-run comparisons of Tables 2 and the teleoperation
must hold. Both families run in lockstep on simulated time, so a run lasts a fixed simulated duration and its
physics does not depend on how fast this machine is (wall-clock timing is printed, not asserted).

The PHANToM runs 6 s of simulated time instead of the suite's 18 s (CI time; metrics from 2 s): the thresholds
and ratios hold at both lengths (scenario files). The teleoperation runs the seed's 30 s: its headline, >= 10x
after the first 2 s, needs the whole length (the slow error pole; 7.3x after 12 s)."""
from pathlib import Path

import numpy as np
import pytest

from dob_control_ros.bag.run import load_params, read_run
from scenario_helpers import assert_comparisons_pass, assert_passed, run_all
from seed_references import replay_ctc_with_reference

PHANTOM = ('el_phantom_nodob', 'el_phantom_ldob', 'el_phantom_velocity_ldob', 'el_phantom_ndob',
           'el_phantom_ndob_observer_node')
PHANTOM_SIM_S = 6.0
TELEOP = ('teleop_nodob', 'teleop_ndob')
TELEOP_SIM_S = 30.0
TELEOP_NODE_SIM_S = 6.0


@pytest.fixture(scope='module')
def phantom_runs(tmp_path_factory):
    return run_all(PHANTOM, tmp_path_factory.mktemp('phantom'), plots=('el_phantom_ndob',), sim_duration=PHANTOM_SIM_S)


@pytest.fixture(scope='module')
def teleop_runs(tmp_path_factory):
    # The node-mode run is compared with the first 6 s of teleop_ndob: too short for its checks (the settled
    # window starts at 8 s; the suite runs it 30 s), long enough for 1500 commands per side.
    return run_all(TELEOP + ('teleop_ndob_observer_node',), tmp_path_factory.mktemp('teleop'), plots=('teleop_ndob',),
                   sim_duration=TELEOP_SIM_S, job_kw={'teleop_ndob_observer_node': {'sim_duration': TELEOP_NODE_SIM_S}})


@pytest.mark.parametrize('name', PHANTOM)
def test_phantom_run_passes_its_checks(phantom_runs, name):
    assert_passed(name, phantom_runs[name])


def test_phantom_observers_compare_as_in_table_2(phantom_runs):
    # NDOB vs no DOB on both joints, vs both LDOBs on joint 3, and the LDOBs vs no DOB where they help.
    assert_comparisons_pass(phantom_runs, {'el_phantom_ndob': 6, 'el_phantom_ldob': 1, 'el_phantom_velocity_ldob': 2,
                                           'el_phantom_ndob_observer_node': 2})
    assert (Path(phantom_runs['el_phantom_ndob']['run_dir']) / 'plots' / 'tracking.png').is_file()


def test_phantom_ndob_estimates_match_an_independent_implementation(phantom_runs):
    """The offline replay re-runs the controller's own observer object; this re-runs the NDOB (30)-(33) as written
    from the seed (tests/seed_references.py) over the recorded states: a bug in the observer that its replay
    reproduces fails here (measured max difference 2.2e-16 N m over 17500 ticks)."""
    run_dir = phantom_runs['el_phantom_ndob']['run_dir']
    ours, recorded = replay_ctc_with_reference(read_run(run_dir), load_params(run_dir))
    assert len(ours) > 0.9 * PHANTOM_SIM_S * 1000
    assert np.max(np.abs(recorded)) > 0.1                  # a real signal: the payload's ~0.15 N m
    assert np.max(np.abs(ours - recorded)) <= 1e-9


@pytest.mark.parametrize('name', TELEOP)
def test_teleop_run_passes_its_checks(teleop_runs, name):
    assert_passed(name, teleop_runs[name])


def test_teleop_ndob_removes_the_offset(teleop_runs):
    # issue: >= 10x smaller RMS master-slave position error with the NDOBs, after the first 2 s and settled
    # (the node-mode run is 12 s: the 30 s comparisons are the embedded run's)
    assert_comparisons_pass({k: teleop_runs[k] for k in TELEOP}, {'teleop_ndob': 2})
    for png in ('positions.png', 'forces.png', 'disturbance_slave.png', 'disturbance_master.png'):
        assert (Path(teleop_runs['teleop_ndob']['run_dir']) / 'plots' / png).stat().st_size > 5000


def test_replay_reproduces_the_ctc_observer_and_scores_a_what_if(phantom_runs):
    """python -m dob_control_ros.replay --node phantom_controller: the CTC node's observer re-run through its
    loop object reproduces the recording exactly; a 10x lower NDOB gain (alpha_d) scores worse against the
    lumped disturbance on joint 3: measured 0.00239 against 0.000263 N m recorded (9.1x, 6 s run); asserted
    >= 4x."""
    from dob_control_ros.replay import replay
    run_dir = phantom_runs['el_phantom_ndob']['run_dir']
    rep = replay(run_dir, 'phantom_controller')
    assert rep['max_abs_diff'] == 0.0 and rep['compared'] > 0.9 * PHANTOM_SIM_S * 1000
    params = load_params(run_dir)
    alpha_d = params['phantom_controller']['ros__parameters']['observer']['alpha_d']
    slow = replay(run_dir, 'phantom_controller', {'observer.alpha_d': 0.1 * alpha_d})
    assert len(slow['estimation_rms_rerun']) == 2            # PHANToM joints 1 and 3
    assert slow['estimation_rms_rerun'][-1] > 4 * slow['estimation_rms_recorded'][-1]


def test_phantom_ndob_as_its_own_node_gives_the_embedded_physics(phantom_runs):
    """Lockstep on simulated time: with the NDOB as its own node (el_observer) the controller acts on each state
    once the observer's estimate of it is in, and the plant waits for the answer, so the tracking is the
    embedded run's bit for bit, and the controller used the observer's estimates (its re-run: 0.0). The
    estimation metric is scored on the plant's truth samples up to the run's end, which depends on when the
    nodes stop: identical on an idle machine, 1.7 % and 4.2 % apart (joints 1 / 3) in one `make test` run
    under load (6002 vs 6120 plant samples received); asserted within 10 %."""
    emb, node = phantom_runs['el_phantom_ndob']['metrics'], phantom_runs['el_phantom_ndob_observer_node']['metrics']
    for key in ('tracking_rms_joint1', 'tracking_rms_joint3'):
        assert node[key] == emb[key], key
    for key in ('estimation_rms_joint1', 'estimation_rms_joint3'):
        assert abs(node[key] - emb[key]) <= 0.1 * emb[key], key
    assert node['observer_replay_max_abs_diff'] == 0.0


def _commands(run_dir, topic):
    from dob_control_ros.bag.reader import read_bag
    from dob_control_ros.evaluation.metrics import stamp_ns
    return {stamp_ns(m): np.array(m.effort) for _, m in read_bag(run_dir, [topic])[topic]}


def test_teleop_ndobs_as_their_own_nodes_give_the_embedded_commands(teleop_runs):
    """Lockstep: with each NDOB as its own node (teleop_observer) each controller steps a sample once its
    observer's estimate of it is in, so both sides' commands are the embedded run's bit for bit over the 6 s
    they share (measured: 0.0 over 1501 commands per side), and the observer nodes and the controllers re-run on
    the bag exactly. Its checks are those of teleop_ndob (the suite runs it 30 s: README)."""
    rep = teleop_runs['teleop_ndob_observer_node']
    assert all(code == 0 for code in rep['exit_codes'].values()), rep['exit_codes']
    m = rep['metrics']
    assert m['node_failures'] == 0 and m['dropped_messages'] == 0 and m['sim_duration_reached'] == 1
    assert m['input_rejections_master'] == 0 and m['input_rejections_slave'] == 0
    for side in ('master', 'slave'):
        assert m[f'observer_replay_max_abs_diff_{side}'] == 0.0 and m[f'controller_replay_max_abs_diff_{side}'] == 0.0
        topic = f'/{side}/joint_commands'
        emb, node = _commands(teleop_runs['teleop_ndob']['run_dir'], topic), _commands(rep['run_dir'], topic)
        common = sorted(set(emb) & set(node))
        assert len(common) >= 0.99 * TELEOP_NODE_SIM_S / 0.004
        assert max(float(np.max(np.abs(emb[s] - node[s]))) for s in common) == 0.0


def test_replay_reproduces_the_teleop_sides_and_scores_other_ndob_gains(teleop_runs):
    """python -m dob_control_ros.replay re-runs each teleoperation node through its loop object: exactly (0.0) on
    command, estimate and channel (every teleop run's checks assert it for both controllers, and for the observer
    nodes where they ran). A what-if on the observer node of the 6 s node-mode run: a 5x lower NDOB gain (L = 10
    instead of the seed's 50) scores worse against the lumped disturbance, a 4x higher one better: measured
    (master) 1.0 / 0.079 against 0.349 N m recorded (2.9x worse, 4.4x better; on the 30 s run 0.406 / 0.0306
    against 0.136); asserted 2x each way."""
    from dob_control_ros.replay import with_overrides
    from dob_control_ros.systems.euler_lagrange.teleop_replay import replay_master_observer
    run_dir = teleop_runs['teleop_ndob_observer_node']['run_dir']
    msgs, params = read_run(run_dir), load_params(run_dir)
    slow, fast = (replay_master_observer(run_dir, with_overrides(params, 'master_observer', {'observer.gain': [g]}),
                                         msgs, True) for g in (10.0, 200.0))
    print('master NDOB estimation RMS: recorded', slow['estimation_rms_recorded'], 'L = 10',
          slow['estimation_rms_rerun'], 'L = 200', fast['estimation_rms_rerun'])
    assert slow['estimation_rms_recorded'] == fast['estimation_rms_recorded']
    assert slow['estimation_rms_rerun'] > 2.0 * slow['estimation_rms_recorded']
    assert fast['estimation_rms_rerun'] < 0.5 * fast['estimation_rms_recorded']
