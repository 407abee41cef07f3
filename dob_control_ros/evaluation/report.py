"""Suite-table helpers every system's table uses: a run's verdict cell, number formatting, picking runs."""
from dob_control_ros.evaluation.params import system_of


def verdict_cell(rep):
    """A suite table's checks cell: two verdicts, the physics (the checks) and the (reported) wall-clock
    timing: 'PASS', 'PASS (timing missed)', 'FAIL (timing met)', 'FAIL (timing missed)'."""
    timing_ok = rep.get('timing_passed', True)
    if rep.get('passed'):
        return 'PASS' if timing_ok else 'PASS (timing missed)'
    if not rep.get('timing_checks'):
        return 'FAIL'
    return 'FAIL (timing met)' if timing_ok else 'FAIL (timing missed)'


def fmt_sig(x, digits=3):
    """x to `digits` significant figures ('-' for None), in exponent form below 1e-3."""
    return '-' if x is None else f'{x:.{digits}g}' if abs(x) >= 1e-3 or x == 0 else f'{x:.{digits}e}'


def fmt(v):
    if isinstance(v, float):
        return 'nan' if v != v else f'{v:.4g}'
    return str(v)


def report_kind(rep):
    """The scenario kind of a runner report (its params' scenario_runner.system)."""
    return system_of(rep.get('params', {}))


def runs_of_kind(reports, *kinds):
    """[(name, report)] of the reports whose scenario kind is one of `kinds`, in order."""
    return [(name, rep) for name, rep in reports.items() if report_kind(rep) in kinds]
