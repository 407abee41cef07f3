"""Mutation score of the pure algorithms (observers/, controllers/, models/) against the unit tests.

    make mutation                                   # installs tools/requirements-mutation.txt, runs this
    .venv/bin/python tools/mutation_score.py [--only 'dob_control_ros/observers/*'] [--max-children 2]
                                             [--workdir /tmp/dob_mutation] [--resume] [--no-diffs]

It copies the tracked files (git ls-files) into a scratch folder, runs mutmut there (every mutant of a function
is tried against the unit tests that call that function; mutmut stops at the first failing test), and prints
per module: mutants, killed, survived, timeouts, no covering test, the score killed / (all - skipped), and
every surviving mutant with its diff. Surviving mutants listed in tools/mutation_equivalents/ are shown with
the reason they are equivalent (behaviour the tests cannot and need not distinguish) and counted apart.
Slow (hours on 2 cores for the three folders): not part of `make test`.
"""
import argparse
import fnmatch
import json
import os
import shutil
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_ONLY = ['dob_control_ros/observers/*', 'dob_control_ros/controllers/*', 'dob_control_ros/models/*']
# The unit tests of pure code: no node processes (those run the code in other processes, out of mutmut's reach).
UNIT_TESTS = ['test/test_models_observers.py', 'test/test_drmpc.py', 'test/test_el_models.py',
              'test/test_el_observers.py', 'test/test_cnric.py', 'test/test_arm_contact.py', 'test/test_urdf_arm.py',
              'test/test_checks.py', 'test/test_wmr_dob_edges.py', 'test/test_el_dob_edges.py',
              'test/test_teleop_edges.py', 'test/test_cnric_edges.py', 'test/test_drmpc_edges.py',
              'test/test_gains_edges.py']
EQUIVALENTS = ROOT / 'tools' / 'mutation_equivalents'          # one YAML per module: mutant name -> why
# --recheck: the tests that re-try a module's survivors (the module's own test files; tools/mutation_check.py)
RECHECK_TESTS = {
    'dob_control_ros/observers/wmr_dob.py': ['test/test_wmr_dob_edges.py', 'test/test_models_observers.py'],
    'dob_control_ros/observers/el_dob.py': ['test/test_el_dob_edges.py', 'test/test_el_observers.py'],
    'dob_control_ros/controllers/ctc.py': ['test/test_el_observers.py'],
    'dob_control_ros/controllers/teleop.py': ['test/test_teleop_edges.py', 'test/test_el_observers.py'],
    'dob_control_ros/controllers/cnric.py': ['test/test_cnric_edges.py', 'test/test_cnric.py'],
    'dob_control_ros/controllers/drmpc.py': ['test/test_drmpc_edges.py', 'test/test_drmpc.py'],
    'dob_control_ros/controllers/gains.py': ['test/test_gains_edges.py'],
}


def copy_tree(dst):
    files = subprocess.run(['git', 'ls-files', '-co', '--exclude-standard'], cwd=ROOT, check=True,
                           capture_output=True, text=True).stdout.split()
    for rel in files:
        src = ROOT / rel
        if src.is_file():
            (dst / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dst / rel)


def write_config(dst, only, tests):
    cfg = dst / 'setup.cfg'
    text = cfg.read_text() if cfg.exists() else ''
    lines = ['', '[mutmut]', 'source_paths =', '    dob_control_ros/', 'only_mutate =']
    lines += [f'    {p}' for p in only]
    lines += ['pytest_add_cli_args_test_selection =']
    lines += [f'    {t}' for t in tests if (dst / t).exists()]
    lines += ['pytest_add_cli_args =', '    -p', '    no:cacheprovider']
    lines += ['also_copy =', '    config/', '    urdf/', '']      # scenario files and the URDF the unit tests read
    cfg.write_text(text + '\n'.join(lines))


def mutmut_bin():
    exe = Path(sys.executable).with_name('mutmut')
    if not exe.exists():
        sys.exit(f'mutmut is not installed in {sys.prefix}: pip install -r tools/requirements-mutation.txt '
                 '(or: make mutation)')
    return str(exe)


def load_results(work):
    from mutmut.stats import status_by_exit_code
    out = {}
    for meta in (work / 'mutants').rglob('*.py.meta'):
        data = json.loads(meta.read_text())
        for name, code in data.get('exit_code_by_key', {}).items():
            out[name] = status_by_exit_code[code]
    return out


def module_of(mutant):
    """dob_control_ros.models.el.xǁPhantomOmniModelǁmass_matrix__mutmut_3 -> dob_control_ros/models/el.py"""
    parts = mutant.split('.')
    for i in range(len(parts), 0, -1):
        cand = ROOT.joinpath(*parts[:i]).with_suffix('.py')
        if cand.is_file():
            return str(cand.relative_to(ROOT))
    return parts[0]


def load_equivalents():
    import yaml
    out = {}
    for f in sorted(EQUIVALENTS.glob('*.yaml')):
        out.update(yaml.safe_load(f.read_text()) or {})
    return out


def diff_of(work, name):
    p = subprocess.run([mutmut_bin(), 'show', name], cwd=work, capture_output=True, text=True)
    return '\n'.join(line for line in p.stdout.splitlines()
                     if line[:1] in '+-' and not line.startswith(('+++', '---')))


def recheck(work, results, equiv, only):
    """Re-try the survivors (and mutants no test covered) that are not explained as equivalent against their
    module's current test files (RECHECK_TESTS): tests written after the run count. Cached in the workdir per
    mutant and per content of those test files. Returns {name: 'killed' | 'survived'}."""
    import hashlib
    sys.path.insert(0, str(ROOT / 'tools'))
    from mutation_check import apply, change_of
    cache_path = work / 'recheck.json'
    cache = json.loads(cache_path.read_text()) if cache_path.exists() else {}
    copy = work.parent / (work.name + '_recheck')
    if copy.exists():
        shutil.rmtree(copy)
    copy.mkdir(parents=True)
    copy_tree(copy)
    out = {}
    for name, status in sorted(results.items()):
        mod = module_of(name)
        tests = RECHECK_TESTS.get(mod)
        if (status not in ('survived', 'no tests') or name in equiv or not tests
                or not any(fnmatch.fnmatch(mod, p) for p in only)):
            continue
        digest = hashlib.sha256(b''.join((ROOT / t).read_bytes() for t in tests if (ROOT / t).exists())).hexdigest()
        key = f'{name} {digest}'
        if key not in cache:
            path, old, new = change_of(work, name)
            try:
                original, mutated = apply(copy, path, old, new)
            except ValueError:
                cache[key] = 'unplaced'
                continue
            (copy / path).write_text(mutated)
            try:
                p = subprocess.run([sys.executable, '-m', 'pytest', '-x', '-q', '-p', 'no:cacheprovider',
                                    *[t for t in tests if (copy / t).exists()]],
                                   cwd=copy, capture_output=True, text=True, timeout=900)
            finally:
                (copy / path).write_text(original)
            cache[key] = 'killed' if p.returncode == 1 else 'survived'
            cache_path.write_text(json.dumps(cache, indent=0))
            print(f'recheck {cache[key]:8s} {name}', flush=True)
        out[name] = cache[key]
    return out


def report(work, only, diffs=True, rechecked=None):
    results = load_results(work)
    equiv = load_equivalents()
    for name, verdict in (rechecked or {}).items():
        if verdict == 'killed':
            results[name] = 'killed'         # by a test written after the run (its module's current tests)
    by_mod = defaultdict(lambda: defaultdict(int))
    survivors = defaultdict(list)
    for name, status in sorted(results.items()):
        mod = module_of(name)
        if not any(fnmatch.fnmatch(mod, p) for p in only):
            continue
        by_mod[mod][status] += 1
        if status in ('survived', 'no tests'):
            survivors[mod].append(name)
    lines = ['| module | mutants | killed | timeout | survived (equivalent) | no tests | score | score without equivalents | not run yet |',
             '|---|---|---|---|---|---|---|---|---|']
    folders = defaultdict(lambda: defaultdict(int))
    for mod in sorted(by_mod):
        c = by_mod[mod]
        eq = sum(1 for n in survivors[mod] if n in equiv)       # survivors and uncovered mutants explained
        total = sum(c.values()) - c['skipped'] - c['not checked']     # not checked: the run is still going
        row = dict(total=total, killed=c['killed'] + c['caught by type check'], timeout=c['timeout'],
                   survived=c['survived'], equivalent=eq, no_tests=c['no tests'], pending=c['not checked'])
        for k, v in row.items():
            folders[mod.split('/')[1]][k] += v
        lines.append(_row(mod, row))
    lines.append('| **per folder** | | | | | | | | |')
    for folder in sorted(folders):
        lines.append(_row(f'{folder}/', folders[folder], bold=True))
    print('\n'.join(lines))
    print('\nscore = (killed + timeout) / mutants; "without equivalents" leaves the survivors explained in '
          'tools/mutation_equivalents/ out of the denominator; "no tests": mutants no unit test reaches (listed '
          'with the survivors).' + (' Rechecked: survivors re-tried against their module\'s current tests.'
                                   if rechecked else ''))
    for mod in sorted(survivors):
        print(f'\n## surviving mutants in {mod} ({len(survivors[mod])})')
        for name in survivors[mod]:
            why = equiv.get(name)
            print(f"- {name.split('.')[-1]}" + (f'  [equivalent: {why}]' if why else ''))
            if diffs:
                for d in diff_of(work, name).splitlines():
                    print(f'      {d}')
    summary = {mod: dict(by_mod[mod]) for mod in by_mod}
    (work / 'mutation_report.json').write_text(json.dumps({'modules': summary, 'survivors': survivors}, indent=1))
    return folders


def _row(label, r, bold=False):
    killed = r['killed'] + r['timeout']
    score = killed / r['total'] if r['total'] else float('nan')
    denom = r['total'] - r['equivalent']
    score_eq = killed / denom if denom else float('nan')
    b = '**' if bold else ''
    return (f"| {b}{label}{b} | {r['total']} | {r['killed']} | {r['timeout']} | {r['survived']} ({r['equivalent']}) | "
            f"{r['no_tests']} | {b}{100 * score:.1f} %{b} | {100 * score_eq:.1f} % | {r.get('pending', 0)} |")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--only', action='append', help='glob of files to mutate (repeatable; default: the three folders)')
    ap.add_argument('--max-children', type=int, default=os.cpu_count() or 2)
    ap.add_argument('--workdir', default='/tmp/dob_mutation')
    ap.add_argument('--resume', action='store_true', help='keep the workdir and mutmut\'s results (re-tests changes)')
    ap.add_argument('--report-only', action='store_true', help='only print the report of an earlier run')
    ap.add_argument('--no-diffs', action='store_true')
    ap.add_argument('--recheck', action='store_true', help='re-try the unexplained survivors against their '
                    "module's current tests (tests written after the run count; cached)")
    a = ap.parse_args(argv)
    only = a.only or DEFAULT_ONLY
    work = Path(a.workdir)
    if not a.report_only:
        if work.exists() and not a.resume:
            shutil.rmtree(work)
        work.mkdir(parents=True, exist_ok=True)
        copy_tree(work)                     # (again with --resume: picks up changed tests and code)
        write_config(work, only, UNIT_TESTS)
        log = work / 'mutmut.log'
        print(f'mutmut run in {work} (log: {log}) ...', flush=True)
        with open(log, 'w') as f:
            code = subprocess.run([mutmut_bin(), 'run', '--max-children', str(a.max_children)], cwd=work,
                                  stdout=f, stderr=subprocess.STDOUT).returncode
        if code != 0:
            print(f'mutmut exited with {code}; the last lines of {log}:')
            print('\n'.join(log.read_text(errors='replace').splitlines()[-20:]))
    rechecked = recheck(work, load_results(work), load_equivalents(), only) if a.recheck else None
    report(work, only, diffs=not a.no_diffs, rechecked=rechecked)
    return 0


if __name__ == '__main__':
    sys.exit(main())
