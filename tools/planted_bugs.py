"""Plant plausible bugs in a scratch copy of the repository, one at a time, and run the tests meant to catch
each: a test that still passes with its bug in place does not guard what it claims to.

    .venv/bin/python tools/planted_bugs.py [NAME ...] [--list] [--workdir /tmp/dob_planted]

Each bug is a one-line change (the file, the exact text, its replacement) and the tests to run (pytest node
ids). Prints one line per bug: CAUGHT (the tests failed, as they must) or MISSED, with the first failing test.
Exit code 1 if any bug was missed. Unit-level bugs only: each runs in seconds to a minute; the scenario-level
versions of these bugs are caught by the scenario checks (README, test/test_*_scenarios.py).
"""
import argparse
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

BUGS = {
    # seed 000
    'mpc_input_set_tighter_than_configured': (
        'dob_control_ros/controllers/drmpc.py', '    wt = w / b\n', '    wt = w / (0.5 * b)\n',
        ['test/test_drmpc.py::test_command_reaches_the_diamond_vertex_the_error_asks_for']),
    'mpc_turn_rate_halved_in_the_nlp': (
        'dob_control_ros/controllers/drmpc.py', 'diamond_rows(U[k][0], U[k][1], par[5], p.a, p.b)',
        'diamond_rows(U[k][0], U[k][1], par[5], p.a, 0.5 * p.b)',
        ['test/test_drmpc.py::test_command_reaches_the_diamond_vertex_the_error_asks_for']),
    'mpc_diamond_margin_too_large': (
        'dob_control_ros/controllers/drmpc.py', 'DIAMOND_MARGIN = 1e-7', 'DIAMOND_MARGIN = 2e-2',
        ['test/test_drmpc.py::test_command_reaches_the_diamond_vertex_the_error_asks_for']),
    'dob1_sign_slip': (
        'dob_control_ros/observers/wmr_dob.py',
        'self.z += h * (-self.gain * (self.z + self.gain * s + b1u))',
        'self.z += h * (-self.gain * (self.z + self.gain * s - b1u))',
        ['test/test_models_observers.py::test_observers_match_the_seed_reference_implementation']),
    'no_dob_estimates_nonzero': (
        'dob_control_ros/observers/wmr_dob.py', '    def estimate(self, xi):\n        return 0.0',
        '    def estimate(self, xi):\n        return 1e-3',
        ['test/test_models_observers.py']),
    'checks_no_interpolation_of_true_disturbance': (
        'dob_control_ros/systems/wheeled_robot/checks.py',
        'd = float(np.interp(float(s - tn[0]), (tn - tn[0]).astype(float), tv))',
        'd = float(tv[max(0, np.searchsorted(tn, s) - 1)])',
        ['test/test_checks.py::test_estimation_interpolates_unmatched_stamps']),
    'checks_count_start_up_wait_as_rejections': (
        'dob_control_ros/systems/wheeled_robot/checks.py', "m['input_rejections'] = int(np.count_nonzero(~ok[first_ok:]))",
        "m['input_rejections'] = int(np.count_nonzero(~ok))",
        ['test/test_checks.py::test_input_rejections_at_start_are_counted_apart']),
    'plot_window_runs_past_the_last_command': (
        'dob_control_ros/evaluation/plots.py', '        end = min(end, float(window_end_s))', '        end = end',
        ['test/test_checks.py::test_plotted_check_window_ends_with_the_metrics_window']),
    # seed 003
    'ndob_gain_four_times_lower': (
        'dob_control_ros/systems/euler_lagrange/schema.py', "alpha = p['observer.alpha_d'] * nu2_bound(p, model, ref)",
        "alpha = 0.25 * p['observer.alpha_d'] * nu2_bound(p, model, ref)",
        ['test/test_el_observers.py::test_phantom_ndob_gain_is_the_designed_alpha_minv']),
    'ndob_sign_slip_on_the_torque': (
        'dob_control_ros/observers/el_dob.py',
        'self.z = self.z + h * (k @ (self.residual_terms(qj, qdj) - tau - self.p(qdj) - self.z))',
        'self.z = self.z + h * (k @ (self.residual_terms(qj, qdj) + tau - self.p(qdj) - self.z))',
        ['test/test_el_observers.py::test_el_ndob_matches_the_seed_reference_implementation']),
    'teleop_master_operator_force_sign': (
        'dob_control_ros/controllers/teleop.py', '            f = mx @ a + nx - fh\n', '            f = mx @ a + nx + fh\n',
        ['test/test_el_observers.py::test_teleop_force_channels_give_the_closed_loops_63_64_pointwise']),
    'teleop_slave_environment_force_sign': (
        'dob_control_ros/controllers/teleop.py', '            f = mx @ a + nx + fe\n', '            f = mx @ a + nx - fe\n',
        ['test/test_el_observers.py::test_teleop_force_channels_give_the_closed_loops_63_64_pointwise']),
    'teleop_force_reflection_sum_instead_of_difference': (
        'dob_control_ros/controllers/teleop.py', 'self.c_mf * (fh - fe)', 'self.c_mf * (fh + fe)',
        ['test/test_el_observers.py::test_teleop_force_channels_give_the_closed_loops_63_64_pointwise']),
    'teleop_ndob_operator_force_sign': (
        'dob_control_ros/controllers/teleop.py', 'meas = mx @ xdd + nx - f_h - f_applied',
        'meas = mx @ xdd + nx + f_h - f_applied',
        ['test/test_el_observers.py::test_teleop_ndob_69_70_estimate_the_disturbance_with_operator_and_environment_forces']),
    # seed 004
    'flexarm_terminal_cost_halved': (
        'dob_control_ros/controllers/flexible_arm_mpc.py', '        Qbar[-n:, -n:] = self.P\n',
        '        Qbar[-n:, -n:] = 0.5 * self.P\n',
        ['test/test_flexible_arm_mpc.py::test_closed_loop_step_keeps_the_constraints_is_recursively_feasible_and_its_cost_decreases']),
    'flexarm_target_ignores_the_disturbance': (
        'dob_control_ros/controllers/flexible_arm_mpc.py', 'self.qp.update(g=g, b=self.B_d @ d)',
        'self.qp.update(g=g, b=0.0 * (self.B_d @ d))',
        ['test/test_flexible_arm_mpc.py::test_target_selection_is_the_steady_state_and_falls_back_to_the_nearest_admissible_one']),
    'flexarm_motor2_reaction_missing': (
        'dob_control_ros/models/flexible_arm.py', 'G_u = np.array([[1, 0], [0, -1], [0, 1], [0, 0]], dtype=float)',
        'G_u = np.array([[1, 0], [0, 0], [0, 1], [0, 0]], dtype=float)',
        ['test/test_flexible_arm_model.py::test_input_matrix_is_the_seeds_and_the_model_matches_the_equations_of_motion']),
    'flexarm_load_on_the_hubs': (
        'dob_control_ros/models/flexible_arm.py', 'G_d = np.array([[0, 0], [1, 0], [0, 0], [0, 1]], dtype=float)',
        'G_d = np.array([[1, 0], [0, 0], [0, 1], [0, 0]], dtype=float)',
        ['test/test_flexible_arm_model.py::test_input_matrix_is_the_seeds_and_the_model_matches_the_equations_of_motion']),
    'flexarm_deflection_bound_doubled': (
        'dob_control_ros/systems/flexible_arm/schema.py', 'upper = np.array([dm, np.inf, am, r1, dm, np.inf, am, r2])',
        'upper = np.array([2 * dm, np.inf, am, r1, 2 * dm, np.inf, am, r2])',
        ['test/test_flexible_arm_mpc.py::test_lqr_baseline_breaks_the_deflection_bound_the_mpc_keeps']),
}


def copy_tree(dst):
    files = subprocess.run(['git', 'ls-files', '-co', '--exclude-standard'], cwd=ROOT, check=True,
                           capture_output=True, text=True).stdout.split()
    for rel in files:
        if (ROOT / rel).is_file():
            (dst / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / rel, dst / rel)


def plant(work, name):
    path, old, new, tests = BUGS[name]
    f = work / path
    text = f.read_text()
    if text.count(old) != 1:
        return 'STALE', f'{path}: the text to replace occurs {text.count(old)} times (update tools/planted_bugs.py)'
    f.write_text(text.replace(old, new))
    try:
        p = subprocess.run([sys.executable, '-m', 'pytest', '-x', '-q', '-p', 'no:cacheprovider', *tests], cwd=work,
                           capture_output=True, text=True, timeout=900)
    finally:
        f.write_text(text)
    failed = [line for line in p.stdout.splitlines() if line.startswith('FAILED')]
    if p.returncode == 1 and failed:
        return 'CAUGHT', failed[0]
    return 'MISSED', f'pytest exit code {p.returncode}: ' + (p.stdout.strip().splitlines() or [''])[-1]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('names', nargs='*')
    ap.add_argument('--list', action='store_true')
    ap.add_argument('--workdir', default='/tmp/dob_planted')
    a = ap.parse_args(argv)
    if a.list:
        for n, (path, _, _, tests) in BUGS.items():
            print(f'{n:55s} {path}  ->  {" ".join(tests)}')
        return 0
    names = a.names or list(BUGS)
    unknown = [n for n in names if n not in BUGS]
    if unknown:
        sys.exit(f'unknown bug(s) {unknown}; --list shows them')
    work = Path(a.workdir)
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    copy_tree(work)
    missed = 0
    for n in names:
        verdict, detail = plant(work, n)
        missed += verdict != 'CAUGHT'
        print(f'{verdict:6s} {n}: {detail}', flush=True)
    return 1 if missed else 0


if __name__ == '__main__':
    sys.exit(main())
