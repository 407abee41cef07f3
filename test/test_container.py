"""Composed mode (nodes/container.py): several real nodes in one process on one executor, still talking over
DDS topics and recorded by the recorder process. The lockstep arm run must give the same physics composed as
in two processes (the plant's simulated time does not depend on where the nodes run), one container process
that exits 0 on SIGINT, every message recorded; the command latency the plant measures reaches the metrics.
Plus the pure parts: the latency histogram, a null threshold removing a base file's check, the scalar
friction path against the vector one, the `composed` key's validation."""
import math
import subprocess
import sys

import numpy as np
import pytest

from scenario_helpers import assert_passed, run_all

SIM_S = 6.0      # the length test_arm_scenarios.py runs (its limits were measured at 6 s and 14 s)


@pytest.fixture(scope='module')
def runs(tmp_path_factory):
    out = tmp_path_factory.mktemp('container')
    return run_all(['arm_free_cnric', 'arm_free_cnric_composed'], out, sim_duration=SIM_S)


def test_composed_run_passes_in_one_process_and_matches_the_processes_run(runs):
    comp, procs = runs['arm_free_cnric_composed'], runs['arm_free_cnric']
    for name, rep in runs.items():
        if name == 'arm_free_cnric':
            continue
        assert_passed(name, rep)
    # One process for both nodes, plus the recorder; SIGINT ended it cleanly.
    assert set(comp['exit_codes']) == {'container', 'mcap_recorder'}, comp['exit_codes']
    assert comp['exit_codes']['container'] == 0
    assert set(procs['exit_codes']) == {'arm_controller', 'arm_plant', 'mcap_recorder'}
    # Lockstep: the same simulated robot whatever the process layout. The runs may differ by the one tick answered
    # as the plant reached its simulated duration (measured: 12003 vs 12002 ticks scored, RMS 1.2e-5 relative
    # apart); limit 1e-4 relative. A composed node reading another member's parameters is off by far more.
    m, mp = comp['metrics'], procs['metrics']
    assert abs(m['ticks_scored'] - mp['ticks_scored']) <= 1
    for key in ('tracking_rms_worst_joint', 'e_nr_max_abs', 'tau_a_peak'):
        assert m[key] == pytest.approx(mp[key], rel=1e-4), key
    assert m['replay_max_abs_diff'] == 0.0
    assert m['ticks_scored'] >= 0.99 * SIM_S * 2000
    # The plant's command latency (state published -> its answer arrives) over every tick of the run.
    # (from the plant's last 1 Hz /diagnostics before the end: up to 1 s of ticks are not in it yet; measured 11828)
    assert m['plant_cmd_latency_samples'] >= (SIM_S - 1.2) * 2000
    assert 0.0 < m['plant_cmd_latency_p50_us'] <= m['plant_cmd_latency_p99_us'] <= m['plant_cmd_latency_max_us'] + 10.0
    assert 0.0 <= m['plant_cmd_latency_within_period_fraction'] <= 1.0


def test_container_refuses_an_unknown_node(tmp_path):
    f = tmp_path / 'p.yaml'
    f.write_text('scenario_runner:\n  ros__parameters:\n    composed: [arm_plant, no_such_node]\n')
    p = subprocess.run([sys.executable, '-m', 'dob_control_ros.nodes.container', '--params-file', str(f)],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode != 0
    assert "unknown node(s) ['no_such_node']" in p.stderr


def test_container_help_names_its_arguments():
    p = subprocess.run([sys.executable, '-m', 'dob_control_ros.nodes.container', '--help'], capture_output=True,
                       text=True, timeout=60)
    assert p.returncode == 0 and '--params-file' in p.stdout and '--nodes' in p.stdout


@pytest.mark.parametrize('composed, why', [(['arm_plant'], 'two or more'), (['arm_plant', 'arm_plant'], 'distinct'),
                                           (['arm_plant', 'phantom_plant'], 'of scenario_runner.nodes')])
def test_composed_key_is_validated(composed, why):
    from dob_control_ros.runner.scenario import load_scenario
    from dob_control_ros.runner.validation import ScenarioError, validate_merged
    params = load_scenario('arm_free_cnric')
    params['scenario_runner']['ros__parameters']['composed'] = composed
    with pytest.raises(ScenarioError, match=why):
        validate_merged(params, 'test')


def test_node_modules_define_one_node_class_each():
    from dob_control_ros import systems
    from dob_control_ros.nodes.container import node_class
    for name, module in systems.node_modules().items():
        assert node_class(module).__name__, name


def test_latency_histogram_percentiles_within_one_bin():
    from dob_control_ros.nodes.common import LatencyHistogram
    rng = np.random.default_rng(3)
    x = rng.gamma(3.0, 2e-4, 20000)              # ~0.6 ms typical, a long tail
    h = LatencyHistogram(5e-4)
    for v in x:
        h.add(float(v))
    for q in (50, 99):
        assert abs(h.percentile_s(q) - np.percentile(x, q)) <= 1.5 * h.BIN_S, q
    s = h.summary()
    assert s['cmd_latency_samples'] == x.size
    assert s['cmd_latency_within_period_fraction'] == pytest.approx(np.mean(x <= 5e-4), abs=1e-12)
    assert s['cmd_latency_max_us'] == pytest.approx(1e6 * x.max())
    h.add(10.0)                                   # beyond the range: counted in the last bin, the max is exact
    assert h.percentile_s(100) == pytest.approx(h.MAX_S + h.BIN_S) and h.max_s == 10.0
    assert LatencyHistogram(1e-3).summary() == {'cmd_latency_samples': 0}


def test_null_threshold_removes_a_check_and_a_missing_metric_still_fails():
    from dob_control_ros.evaluation.checks import evaluate
    res = evaluate({'a': 1.0}, {'max_a': 2.0, 'min_sim_duration_reached': None, 'max_b': 1.0})
    assert [(c['name'], c['passed']) for c in res] == [('max_a', True), ('max_b', False)]


def test_friction_scalar_path_equals_the_vector_law():
    from dob_control_ros.models.friction import StribeckFriction
    fr = StribeckFriction([0.4, 0.4, 0.3, 0.1, 0.1, 0.1], [0.6, 0.4, 0.35, 0.1, 0.2, 0.1], [0.5, 0.5, 0.3, 0.1, 0.1, 0.1],
                          [0.05, 0.05, 0.04, 0.05, 0.03, 0.05], 0.01)
    rng = np.random.default_rng(0)
    for _ in range(200):
        qd = rng.normal(0.0, 0.1, 6)
        fast = fr.torque(qd)
        ref = (fr.fc * np.tanh(qd / fr.v_eps) * (1.0 - np.exp(-(qd / fr.vs) ** 2))
               + fr.fs * np.tanh(qd / fr.v_eps) * np.exp(-(qd / fr.vs) ** 2) + fr.fv * qd)
        assert np.max(np.abs(fast - ref)) <= 1e-14
    batch = rng.normal(0.0, 0.1, (5, 6))          # a 2-D batch takes the numpy path
    assert np.allclose(fr.torque(batch), np.array([fr.torque(r) for r in batch]), atol=1e-14)
    assert math.isclose(float(fr.torque(np.zeros(6))[0]), 0.0)


def test_run_nodes_refuses_two_members_with_their_own_main_loop(tmp_path):
    """Only one member may drive the executor (its run()); two would each spin it: refused with exit 2, and every
    member built so far is shut down cleanly (stop marks printed)."""
    script = tmp_path / 'two_loops.py'
    script.write_text(
        'from dob_control_ros.nodes.common import DobNode, run_nodes\n'
        'class A(DobNode):\n'
        '    def __init__(self):\n'
        '        super().__init__("loop_a")\n'
        '    def run(self, executor, stop):\n'
        '        pass\n'
        'class B(A):\n'
        '    def __init__(self):\n'
        '        DobNode.__init__(self, "loop_b")\n'
        'run_nodes([(A, None), (B, None)])\n')
    from dob_control_ros.runner.process import ros_env
    p = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=60,
                       env=ros_env(unique_domain()))
    assert p.returncode == 2, p.stdout + p.stderr
    assert 'cannot compose loop_a, loop_b' in p.stderr
    assert 'stopping: loop_a' in p.stdout and 'stopping: loop_b' in p.stdout


def unique_domain():
    from ros_harness import unique_domain_id
    return unique_domain_id()
