"""The wheeled robot's rows of the suite summary (seed 000's comparison table)."""
from dob_control_ros.evaluation.report import fmt, runs_of_kind, verdict_cell

SUITE_COLUMNS = [('tracking_rms_m', 'RMS pos. err. [m]'), ('estimation_rms_ratio', 'RMS d-est. err. / ampl.'),
                 ('constraint_violations', 'input-set violations'), ('solve_time_p50_s', 'solve p50 [ms]'),
                 ('solve_time_p99_s', 'solve p99 [ms]'), ('feasibility_active_fraction', 'feas. active')]


def suite_rows(reports, comparisons):
    rows = []
    for name, rep in runs_of_kind(reports, 'wmr'):
        m = rep['metrics']
        row = {'scenario': name, 'passed': rep['passed'], 'verdict': verdict_cell(rep)}
        for key, _ in SUITE_COLUMNS:
            row[key] = m.get(key)
        row['improvement_vs_baseline'] = comparisons.get(name, {}).get('value')
        rows.append(row)
    return rows


def suite_markdown(rows, comparisons):
    head = ['scenario'] + [h for _, h in SUITE_COLUMNS] + ['tracking gain vs baseline', 'checks']
    lines = ['| ' + ' | '.join(head) + ' |', '|' + '---|' * len(head)]
    for r in rows:
        cells = [r['scenario']]
        for key, _ in SUITE_COLUMNS:
            v = r.get(key)
            if v is not None and key.endswith('_s'):
                v = 1e3 * v
            cells.append(fmt(v) if v is not None else '-')
        c = comparisons.get(r['scenario'])
        cells.append('-' if not c else f"{fmt(c['value'])}x (need >= {fmt(c.get('threshold'))}x)"
                     f" {'PASS' if c['passed'] else 'FAIL'}")
        cells.append(r.get('verdict', 'PASS' if r['passed'] else 'FAIL'))
        lines.append('| ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines) + '\n'


def suite_table(reports, comparisons):
    rows = suite_rows(reports, comparisons)
    return suite_markdown(rows, comparisons) if rows else ''
