"""End to end, seed 000: the scenario runner starts real node processes over DDS, records, checks offline.
Every wheeled-robot scenario runs here (N = 80 and 8, the asynchronous plant, harmonic, unknown and noise
disturbances, each observer, the real-time iteration): its report must pass, i.e. every check of its scenario file with the measured
values and margins stated there (tracking and estimation errors, the input set reached and never left, no
stop fallback beyond the stated fraction, no rejected input after start-up, replay exact), and the
comparisons against the no-DOB baselines must hold.

The runs are 12 s of wall clock instead of the suite's 20 s (CI time; metrics over the second half). The
thresholds hold at both lengths (measured at both, scenario files). Wall-clock timing (solve p99, late
periods) is printed, not asserted: the physics checks carry margins for a loaded machine."""
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from ros_harness import ROOT, node_env, unique_domain_id
from dob_control_ros.bag.run import load_params, read_run
from dob_control_ros.bag.reader import bag_info, read_bag
from dob_control_ros.runner import list_scenarios
from dob_control_ros.systems.wheeled_robot.interface import CMD_VEL
from scenario_helpers import assert_comparisons_pass, assert_passed, run_all
from seed_references import replay_wmr_with_reference

# the link-fault and two-host scenarios run in test_faults.py (the first at its full length: its fault counts are
# set for it; the second needs root for its network namespaces), the figure-eight in test_reference_nodes.py (its
# no-DOB baseline and the replay of its bag in the suite)
WMR = tuple(n for n, _ in list_scenarios() if n.startswith('wmr_')
            and not n.endswith(('_link_faults', '_two_hosts', '_figure_eight', '_replay')))
DURATION_S = 12.0


@pytest.fixture(scope='module')
def wmr_runs(tmp_path_factory):
    assert len(WMR) == 15, WMR
    return run_all(WMR, tmp_path_factory.mktemp('runs'), plots=('wmr_dob2_harmonic_n80',), duration=DURATION_S)


@pytest.mark.parametrize('name', WMR)
def test_wmr_run_passes_its_checks(wmr_runs, name):
    assert_passed(name, wmr_runs[name])
    m = wmr_runs[name]['metrics']
    assert m['observer_replay_max_abs_diff'] is not None and m['observer_replay_max_abs_diff'] <= 1e-9


def test_observers_beat_no_dob_by_the_stated_ratios(wmr_runs):
    # DOB2 and DOB1 vs no DOB under the harmonic disturbance, DOB1 vs no DOB under noise (scenario files)
    assert_comparisons_pass(wmr_runs, {'wmr_dob2_harmonic_n80': 1, 'wmr_dob1_harmonic_n80': 1,
                                       'wmr_dob1_noise_n80': 1, 'wmr_dob2_harmonic_n80_observer_node': 1,
                                       'wmr_dob2_harmonic_n80_hw': 1, 'wmr_dob2_harmonic_n80_rti': 1})


@pytest.mark.parametrize('name', [n for n in WMR if '_dob' in n])
def test_recorded_estimates_match_an_independent_implementation(wmr_runs, name):
    """The replay re-runs the controller's own observer object; this re-runs DOB1/DOB2 as written from the seed's
    Case 1 / Case 2 equations (test/seed_references.py: matrix forms, gradients by finite differences) with the
    inputs the controller recorded. Measured max difference 1.4e-10 m/s over 9 runs (the finite-difference
    gradient); a sign slip in an observer gives differences of order 0.1."""
    run_dir = wmr_runs[name]['run_dir']
    ours, recorded = replay_wmr_with_reference(read_run(run_dir), load_params(run_dir))
    assert len(ours) >= 0.5 * DURATION_S / 0.05     # at least the metrics window (start-up varies with load)
    assert np.ptp(recorded) > 0.1
    assert np.max(np.abs(ours - recorded)) <= 1e-8


def test_bag_is_rosbag2_readable_by_rosbags_and_plots_exist(wmr_runs):
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore
    run_dir = Path(wmr_runs['wmr_dob2_harmonic_n80']['run_dir'])
    store = get_typestore(Stores.ROS2_JAZZY)
    n = 0
    with Reader(run_dir) as reader:
        conns = [c for c in reader.connections if c.topic == CMD_VEL]
        for conn, _, raw in reader.messages(connections=conns):
            msg = store.deserialize_cdr(raw, conn.msgtype)
            assert abs(msg.twist.linear.x) <= 1.0
            n += 1
    assert n == len(read_bag(run_dir, [CMD_VEL])[CMD_VEL]) > 0.8 * DURATION_S / 0.05
    for png in ('trajectory.png', 'tracking_error.png', 'disturbance.png', 'solve_time.png', 'inputs.png'):
        assert (run_dir / 'plots' / png).stat().st_size > 5000


def test_runner_ctrl_c_stops_everything_and_leaves_a_closed_bag(tmp_path):
    cmd = [sys.executable, '-m', 'dob_control_ros.runner', 'run', 'wmr_dob2_harmonic_n8', '--duration', '60',
           '--bags-dir', str(tmp_path), '--no-plots', '--domain-id', str(unique_domain_id())]
    proc = subprocess.Popen(cmd, cwd=ROOT, env=node_env(0), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True)
    time.sleep(12.0)
    proc.send_signal(signal.SIGINT)
    out, _ = proc.communicate(timeout=60)
    assert 'interrupted' in out
    assert proc.returncode == 1, out            # interrupted runs are not passed
    (run_dir,) = [p for p in tmp_path.iterdir() if p.is_dir()]
    info = bag_info(run_dir)
    assert info.complete and info.message_count > 100, info
    report = json.loads((run_dir / 'report.json').read_text())
    assert report['interrupted'] and report['metrics']['dropped_messages'] == 0
    assert all(code == 0 for code in report['exit_codes'].values()), report['exit_codes']
    # No process of the run survives it.
    ps = subprocess.run(['pgrep', '-f', str(run_dir)], capture_output=True, text=True)
    assert ps.stdout.strip() == ''


def test_runner_reports_a_killed_node_and_still_closes_the_bag(tmp_path):
    cmd = [sys.executable, '-m', 'dob_control_ros.runner', 'run', 'wmr_dob2_harmonic_n8', '--duration', '60',
           '--bags-dir', str(tmp_path), '--no-plots', '--domain-id', str(unique_domain_id())]
    proc = subprocess.Popen(cmd, cwd=ROOT, env=node_env(0), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True)
    deadline = time.monotonic() + 60
    pid = None
    while time.monotonic() < deadline and pid is None:
        time.sleep(0.5)
        found = subprocess.run(['pgrep', '-f', f'sim_nodes.wmr_plant.*{tmp_path}'], capture_output=True, text=True)
        pid = int(found.stdout.split()[0]) if found.stdout.strip() else None
    assert pid, 'plant process never appeared'
    time.sleep(4.0)
    subprocess.run(['kill', '-9', str(pid)], check=True)
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 1, out
    (run_dir,) = [p for p in tmp_path.iterdir() if p.is_dir()]
    report = json.loads((run_dir / 'report.json').read_text())
    assert report['node_failures']['wmr_plant']['exit_code'] == -9
    assert report['metrics']['node_failures'] == 1 and not report['passed']
    # The others were stopped cleanly, the bag is closed and readable.
    assert report['exit_codes']['drmpc_controller'] == 0 and report['exit_codes']['mcap_recorder'] == 0
    assert bag_info(run_dir).complete
    # The controller saw the plant go silent: zero velocity for the stale input.
    statuses = [{kv.key: kv.value for kv in m.status[0].values}
                for _, m in read_bag(run_dir, ['/controller/mpc_status'])['/controller/mpc_status']]
    assert any(s['input_error'] == 'stale' for s in statuses)
    stale = [s for s in statuses if s['input_error'] == 'stale']
    assert all(float(s['cmd_v']) == 0.0 and float(s['cmd_w']) == 0.0 for s in stale)


def test_observer_node_mode_controls_with_the_observer_nodes_estimates(wmr_runs):
    """observer.mode node: every controller tick after start-up used the wmr_observer node's estimate of the
    odometry sample it names (the replay re-runs the observer node's loop over its own steps and compares
    with what it published and with what the controller used: the run's observer_replay_max_abs_diff)."""
    from dob_control_ros.systems.wheeled_robot import interface as wi
    from dob_control_ros.systems.wheeled_robot.observer_replay import replay_messages, status_dicts
    run = wmr_runs['wmr_dob2_harmonic_n80_observer_node']
    msgs, params = read_run(run['run_dir']), load_params(run['run_dir'])
    events = [st.get('observer_event') for _, st in status_dicts(msgs[wi.MPC_STATUS])]
    # Start-up (the controller ticks before the plant and the observer publish) took 3.4-6.4 s of a run in
    # local runs and more on CI, so count from the first estimate used: from there on every tick used one
    # (the scenario's max_input_rejections: 0 says the same), over at least the metrics window (second half),
    # except the ticks on odometry older than odom_timeout_s (a stall of the machine: a timing event, counted by the
    # run's input_rejections_stale; 5 ticks in 0.3 s once in a fresh-clone `make test`, 0 on an idle machine).
    rows = [st for _, st in status_dicts(msgs[wi.MPC_STATUS])]
    assert set(events) <= {'node', 'none'} and 'node' in events
    start = events.index('node')
    after = [st.get('observer_event') for st in rows[start:] if st.get('input_error') != 'stale']
    stale = sum(1 for st in rows[start:] if st.get('input_error') == 'stale')
    assert stale == run['metrics']['input_rejections_stale']
    assert after.count('none') == 0 and len(after) >= 0.5 * DURATION_S / 0.05
    rep = replay_messages(msgs, params)
    assert rep['max_abs_diff_used'] == 0.0 and rep['max_abs_diff'] == 0.0
    assert len(rep['replayed']) >= len(after) - 1      # one step per odometry sample


def _replay_cli(*args):
    return subprocess.run([sys.executable, '-m', 'dob_control_ros.replay', *map(str, args)], capture_output=True,
                          text=True, timeout=300, cwd=ROOT)


def test_replay_cli_reproduces_the_controller_and_the_observer_node(wmr_runs):
    """python -m dob_control_ros.replay re-runs each node through its loop object: exactly (0.0) for the
    embedded observer of the controller and for the observer node; a node that did not run is refused."""
    embedded = wmr_runs['wmr_dob2_harmonic_n80']['run_dir']
    node = wmr_runs['wmr_dob2_harmonic_n80_observer_node']['run_dir']
    p = _replay_cli(embedded, '--node', 'drmpc_controller')
    assert p.returncode == 0 and 'max |recorded - re-run| = 0 ' in p.stdout, p.stdout + p.stderr
    p = _replay_cli(node, '--node', 'wmr_observer')
    assert p.returncode == 0 and 'max |recorded - re-run| = 0 ' in p.stdout, p.stdout + p.stderr
    p = _replay_cli(embedded, '--node', 'wmr_observer')
    assert p.returncode == 2 and 'observer.mode embedded' in p.stderr
    p = _replay_cli(embedded, '--node', 'drmpc_controler')
    assert p.returncode == 2 and "did you mean 'drmpc_controller'" in p.stderr


def test_replay_what_if_scores_other_observer_poles_against_the_true_disturbance(wmr_runs, tmp_path):
    """--set re-runs the observer with other parameters on the recorded trajectory and scores it against
    /robot/true_disturbance. Measured on a 20 s run: recorded 0.0041 m/s, poles 2x faster 0.0037, 4x slower
    0.17 (the estimate lags the 1 and 2 rad/s harmonics). Asserted: the re-run of the recorded parameters
    scores as recorded, and the slow poles score at least 5x worse than the recording."""
    from dob_control_ros.replay import replay
    run_dir = wmr_runs['wmr_dob2_harmonic_n80']['run_dir']
    same = replay(run_dir, 'drmpc_controller', {'observer.dob2_poles': [-2.0, -2.5, -3.0, -3.5]})
    assert same['max_abs_diff'] == 0.0
    assert same['estimation_rms_rerun'] == same['estimation_rms_recorded'] < 0.02
    slow = replay(run_dir, 'drmpc_controller', {'observer.dob2_poles': [-0.5, -0.6, -0.7, -0.8]})
    assert slow['estimation_rms_rerun'] > 5 * slow['estimation_rms_recorded']
    p = _replay_cli(run_dir, '--node', 'drmpc_controller', '--set', 'observer.dob2_poles=[-4, -4.5, -5, -5.5]',
                    '--json', tmp_path / 'r.json')
    assert p.returncode == 0 and 'RMS estimation error vs the true disturbance' in p.stdout
    assert json.loads((tmp_path / 'r.json').read_text())['estimation_rms_rerun'] < 0.02
    p = _replay_cli(run_dir, '--node', 'drmpc_controller', '--set', 'observer.dob2_poles=[1, 2, 3, 4]')
    assert p.returncode == 2 and "'observer.dob2_poles'" in p.stderr and 'out of range' in p.stderr
