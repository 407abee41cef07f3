"""Seed 004 end to end: the flexible arm's plant, observer and controller as separate processes over DDS, in
lockstep, recorded and checked offline. Each report must pass its scenario's checks (thresholds beside their
measured values in config/flexarm_*.yaml); the headline numbers are asserted here too, with the independent
references the replays cannot give (an exact re-simulation of the plant from the recorded commands, the
controller's cost decrease, the load the plant applied).

In make test: the state MPC's step (6 s simulated), the offset-free load run and its baseline without disturbance
states (10 s, the seed's length), the NaN-sample fault on the output path (3 s) and on the state path (3 s). The
suite runs all 11 scenarios (the state-feedback baselines, both sample times, both noise levels, the hardware's
torque bounds)."""
import numpy as np
import pytest

from scenario_helpers import assert_passed, run_all
from dob_control_ros.bag.run import load_params, read_run
from dob_control_ros.evaluation.params import flat_params
from dob_control_ros.models.flexible_arm import LinearPlant, load_for_deflection
from dob_control_ros.systems.flexible_arm import interface as iface
from dob_control_ros.systems.flexible_arm.checks import status_rows
from dob_control_ros.systems.flexible_arm.loops import state_sample
from dob_control_ros.systems.flexible_arm.schema import PLANT_PARAMS, arm_from_params

NAMES = ['flexarm_step_state_mpc', 'flexarm_load_output_mpc', 'flexarm_load_output_mpc_no_dob',
         'flexarm_fault_output_mpc', 'flexarm_fault_state_mpc']
STATE_FAULT = {'scenario_runner': {'ros__parameters': {'scenario': 'flexarm_fault_state_mpc',
                                                       'checks': {'max_input_rejections': 2,
                                                                  # 3 s: 1.5 s after settling (measured 4.9e-4)
                                                                  'max_steady_offset_rad': 1e-3}}},
               'flexible_arm_plant': {'ros__parameters': {'fault': {'nan_samples': [50, 51]}, 'sim_duration_s': 3.0}}}


@pytest.fixture(scope='module')
def runs(tmp_path_factory):
    out = tmp_path_factory.mktemp('flexarm_runs')
    names = NAMES[:-1]
    reps = run_all(names, out)
    from dob_control_ros.runner import run_scenario
    from ros_harness import unique_domain_id
    reps['flexarm_fault_state_mpc'] = run_scenario('flexarm_step_state_mpc', bags_dir=out, plots=False, quiet=True,
                                                   domain_id=unique_domain_id(), overrides=STATE_FAULT)
    return reps


@pytest.mark.parametrize('name', NAMES[:-1])
def test_flexible_arm_run_passes_its_checks(runs, name):
    assert_passed(name, runs[name])


def test_state_mpc_step_numbers_and_an_exact_resimulation_of_the_plant(runs):
    rep = runs['flexarm_step_state_mpc']
    m = rep['metrics']
    assert m['settling_steps'] == 76 and m['overshoot_pct'] == 0.0            # deterministic (lockstep)
    assert m['state_constraint_excess'] < 1e-6 and m['controller_replay_max_abs_diff'] <= 1e-12
    assert m['vf_decrease_in_xf_fraction'] == 1.0 and m['samples_in_terminal_set'] > 200
    # the recorded states are the plant's physics: re-simulate from x(0) with the recorded commands
    msgs, params = read_run(rep['run_dir']), load_params(rep['run_dir'])
    pp = flat_params(params, 'flexible_arm_plant', PLANT_PARAMS)
    states = sorted((s, x) for s, x in (state_sample(msg)[1:] for _, msg in msgs[iface.STATE]))
    cmds = {int(r['sample_stamp_ns']): np.array([r['u1'], r['u2']]) for r in status_rows(msgs)}
    plant = LinearPlant(arm_from_params(pp, 'arm'), pp['substep_s'], states[0][1])
    worst = 0.0
    for (s, x), (_, x_next) in zip(states[:-1], states[1:]):
        for _ in range(20):
            plant.step(cmds[s])
        worst = max(worst, float(np.max(np.abs(plant.x - x_next))))
        plant.x = x_next.copy()
    assert worst < 1e-12


def test_offset_free_design_removes_the_load_offset_the_plain_observer_leaves(runs):
    good, bad = runs['flexarm_load_output_mpc']['metrics'], runs['flexarm_load_output_mpc_no_dob']['metrics']
    assert good['steady_offset_rad'] < 1e-9 and bad['steady_offset_rad'] > 0.17
    assert good['d_convergence_s'] == pytest.approx(0.48, abs=0.021)
    assert good['observer_replay_max_abs_diff'] <= 1e-12 and good['controller_replay_max_abs_diff'] <= 1e-12
    # the estimate converged to the load the plant applied (not to a copy of the observer's own model)
    params = load_params(runs['flexarm_load_output_mpc']['run_dir'])
    pp = flat_params(params, 'flexible_arm_plant', PLANT_PARAMS)
    true_load = load_for_deflection(arm_from_params(pp, 'arm'), pp['load.deflection'])
    assert [good['load_1'], good['load_2']] == pytest.approx(true_load.tolist(), rel=1e-12)
    assert good['d_error_final'] < 1e-6 * np.max(np.abs(true_load)) * 1e3


def test_nan_samples_are_coasted_over_on_the_output_path_and_answered_safely_on_the_state_path(runs):
    out = runs['flexarm_fault_output_mpc']
    msgs = read_run(out['run_dir'])
    events = [r['event'] for r in status_rows(msgs, iface.OBSERVER_STATUS)]
    assert events.count('predicted') == 2 and events.count('reset') == 1 and events.count('lost') == 0
    assert out['metrics']['input_rejections'] == 0 and out['metrics']['settled'] == 1
    st = runs['flexarm_fault_state_mpc']
    assert_passed('flexarm_fault_state_mpc', st)
    rows = status_rows(read_run(st['run_dir']))
    bad = [r for r in rows if r['input_ok'] != 'true']
    assert [r['sample_stamp_ns'] for r in bad] == [50 * 20_000_000, 51 * 20_000_000]
    assert {r['input_error'] for r in bad} == {'nan'} and {r['fallback'] for r in bad} == {'last_state_lqr'}
    assert all(abs(r['u1']) <= 100.0 and abs(r['u2']) <= 100.0 for r in bad)
    assert st['metrics']['applied_mismatch'] == 0 and st['metrics']['settled'] == 1


@pytest.mark.parametrize('name', ['flexarm_load_output_mpc', 'flexarm_fault_state_mpc'])
def test_in_process_closed_loop_is_the_node_run(runs, name):
    """schema.closed_loop (the sweeps' harness) steps the same loop objects in the nodes' lockstep order: it
    reproduces the recorded run exactly, so a sweep's numbers are those the nodes would give."""
    from dob_control_ros.systems.flexible_arm.schema import CONTROLLER_PARAMS, closed_loop
    rep = runs[name]
    msgs, params = read_run(rep['run_dir']), load_params(rep['run_dir'])
    pp = flat_params(params, 'flexible_arm_plant', PLANT_PARAMS)
    cp = flat_params(params, 'flexible_arm_controller', CONTROLLER_PARAMS)
    sim = closed_loop(pp, cp, pp['sim_duration_s'])
    cmds = {int(r['sample_stamp_ns']): np.array([r['u1'], r['u2']]) for r in status_rows(msgs)}
    rec_u = np.array([cmds[k] for k in sorted(cmds)])
    assert rec_u.shape == sim['u'].shape
    # bit-identical in most runs; numpy's SIMD sums depend on the arrays' memory alignment, which differs from
    # process to process (1.7e-18 N m seen once at one sample): the limit is far below any physical effect
    np.testing.assert_allclose(sim['u'], rec_u, rtol=0.0, atol=1e-9)
