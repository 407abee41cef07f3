"""Shared by the end-to-end scenario tests: run scenarios through the runner and judge their reports.

A scenario test asserts that the run's report passed, i.e. every check of its YAML (thresholds set from
measured values, stated beside each one), plus the runner's facts (exit codes, nothing dropped, no node
failure). The wall-clock figures (timing_checks) are printed, not asserted: on a loaded 2-core machine they
measure the machine (evaluation/checks.py); the lockstep scenarios' physics does not depend on them.
"""
from ros_harness import unique_domain_id
from dob_control_ros.runner import compare_reports, run_scenario


def run_all(names, out, plots=(), **kw):
    """Run each scenario once; figures only for the runs named in ``plots`` (drawing them costs ~2 s a run)."""
    return {name: run_scenario(name, bags_dir=out, plots=name in plots, domain_id=unique_domain_id(), quiet=True,
                               **kw)
            for name in names}


def failed(checks):
    return [(c['name'], c['value'], c['op'], c['threshold']) for c in checks if not c['passed']]


def assert_passed(name, rep):
    timing = failed(rep.get('timing_checks', []))
    print(f"{name}: timing {'met' if not timing else f'missed {timing}'}")
    assert rep['passed'], (name, failed(rep['checks']), rep.get('node_failures'), rep.get('notes'))
    assert all(code == 0 for code in rep['exit_codes'].values()), (name, rep['exit_codes'])
    m = rep['metrics']
    assert m['node_failures'] == 0 and m['dropped_messages'] == 0, name


def assert_comparisons_pass(reports, expected):
    """Every cross-run comparison of the scenario files passed; ``expected``: {scenario: number of entries}, so a
    comparison that silently disappeared from a scenario file fails too."""
    comp = compare_reports(reports)
    assert {k: len(v['entries']) for k, v in comp.items()} == expected, comp
    for name, c in comp.items():
        for e in c['entries']:
            print(f"{name} vs {e['baseline']}: {e['metric']} ratio {e['value']} (need {e['threshold']})")
        assert c['passed'], (name, c['entries'])
    return comp
