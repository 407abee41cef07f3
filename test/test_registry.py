"""A system added through the registry only: test/fixtures/toy_system (a first-order plant with a constant
disturbance, a DOB + P controller node, its evaluation) is named in DOB_CONTROL_ROS_SYSTEMS and put on
PYTHONPATH; nothing in dob_control_ros names it. The runner validates its scenario against its schemas, starts
its nodes as processes over DDS, records, and scores the bag with its checks; the offline CLI in a fresh process
finds it the same way. With the observer off the disturbance is not estimated and the same checks fail."""
import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from dob_control_ros import systems
from dob_control_ros.runner import run_scenario
from dob_control_ros.runner.suite import suite_tables
from dob_control_ros.runner.validation import ScenarioError

ROOT = Path(__file__).resolve().parents[1]
FIXTURES = ROOT / 'test' / 'fixtures'
# Measured (3 runs each on an idle machine): RMS over the last 20 % of the run, tracking 4e-11 .. 5e-11 and
# estimation 6e-16 with the observer on (it is exact for the Euler plant); one run under the load of a parallel
# `make test` reached a 5e-3 peak tracking error (late samples on the wall clock). With the observer off the
# steady error is d/(a + k) = 0.083 (0.092 in one run) and the estimate stays 0 (error 0.5). Limits 0.02: 4x
# above that loaded peak, 4x below the broken run.
CHECKS = {'max_tracking_error_final': 0.02, 'max_estimation_error_final': 0.02, 'max_node_failures': 0,
          'max_dropped_messages': 0, 'min_state_samples': 100}


@pytest.fixture()
def toy(monkeypatch):
    monkeypatch.syspath_prepend(str(FIXTURES))
    monkeypatch.setenv('PYTHONPATH', str(FIXTURES))
    monkeypatch.setenv(systems.ENV_VAR, 'toy_system')
    systems.reload()
    yield
    monkeypatch.delenv(systems.ENV_VAR)
    systems.reload()


def toy_scenario(tmp_path, name, observer_gain=10.0):
    data = {'scenario_runner': {'ros__parameters': {
                'description': 'toy', 'system': 'toy', 'nodes': ['toy_controller', 'toy_plant'], 'duration_s': 4.0,
                'checks': CHECKS}},
            'toy_plant': {'ros__parameters': {'d': 0.5}},
            'toy_controller': {'ros__parameters': {'observer_gain': observer_gain}}}
    path = tmp_path / f'{name}.yaml'
    path.write_text(yaml.safe_dump(data))
    return path


def test_the_registry_lists_the_toy_system_only_when_named(toy):
    names = [s.name for s in systems.all_systems()]
    assert {'arm_cnric', 'euler_lagrange', 'multirotor', 'wheeled_robot'} <= set(names[:-1])
    assert names[-1] == 'toy_first_order'
    assert systems.node_modules()['toy_plant'] == 'toy_system.plant'
    assert systems.scenario_kind('toy')[0].name == 'toy_first_order'


def test_toy_scenario_typo_is_refused_through_its_own_schema(toy, tmp_path):
    path = toy_scenario(tmp_path, 'typo')
    data = yaml.safe_load(path.read_text())
    data['toy_controller']['ros__parameters'] = {'observer_gian': 1.0}
    path.write_text(yaml.safe_dump(data))
    from dob_control_ros.runner import load_scenario
    with pytest.raises(ScenarioError, match=r"toy_controller: unknown parameter 'observer_gian' \(did you mean "
                                            r"'observer_gain'\?\)"):
        load_scenario(str(path))


def test_toy_system_runs_end_to_end_and_its_checks_decide(toy, tmp_path):
    good = run_scenario(str(toy_scenario(tmp_path, 'toy_dob')), bags_dir=tmp_path / 'bags', quiet=True,
                        plots=False)
    assert good['passed'], good['checks']
    m = good['metrics']
    # the offline CLI, a fresh process, finds the system through the same environment variable
    p = subprocess.run([sys.executable, '-m', 'dob_control_ros.evaluation.checks', good['run_dir'], '--no-plots'],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stdout + p.stderr
    assert json.loads((Path(good['run_dir']) / 'report.json').read_text())['passed']

    bad = run_scenario(str(toy_scenario(tmp_path, 'toy_nodob', observer_gain=0.0)), bags_dir=tmp_path / 'bags',
                       quiet=True, plots=False)
    assert not bad['passed']
    failed = {c['name'] for c in bad['checks'] if not c['passed']}
    assert failed == {'max_tracking_error_final', 'max_estimation_error_final'}
    assert bad['metrics']['estimation_error_final'] == pytest.approx(0.5, abs=1e-9)
    assert bad['metrics']['tracking_error_final'] == pytest.approx(0.5 / 6.0, rel=0.15)
    table = suite_tables({'toy_dob': good, 'toy_nodob': bad}, {})
    assert '| toy_dob |' in table and '| toy_nodob |' in table and 'FAIL' in table
