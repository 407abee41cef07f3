"""Re-try surviving mutants of a mutation run against chosen tests, without a new mutmut run.

    .venv/bin/python tools/mutation_check.py --module dob_control_ros/controllers/ctc.py --tests test/test_el_observers.py
    .venv/bin/python tools/mutation_check.py NAME [NAME ...] --tests test/test_x.py [--workdir /tmp/dob_mutation]

For each mutant (by default every survivor of --module in the run under --workdir, see tools/mutation_score.py)
it takes the mutant's change from `mutmut show`, applies it to a scratch copy of this checkout, runs the given
tests (pytest -x) and restores the file: KILLED when a test fails, SURVIVED when all pass. For writing the test
that kills a mutant, or checking that a mutant listed in tools/mutation_equivalents/ really survives them all.
"""
import argparse
import json
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def survivors(work, module):
    meta = work / 'mutants' / (module + '.meta')
    data = json.loads(meta.read_text())['exit_code_by_key']
    return [k for k, v in data.items() if v == 0]


def change_of(work, name):
    """(path, old text, new text) of the mutant: its diff hunk with context, as text to find and replace."""
    mutmut = Path(sys.executable).with_name('mutmut')
    out = subprocess.run([str(mutmut), 'show', name], cwd=work, capture_output=True, text=True).stdout.splitlines()
    path = next(line[4:].strip() for line in out if line.startswith('--- '))
    old, new, in_hunk = [], [], False
    for line in out:
        if line.startswith('@@'):
            in_hunk = True
            continue
        if not in_hunk or line.startswith(('+++', '---')):
            continue
        tag, text = line[:1], line[1:]
        if tag in (' ', '-'):
            old.append(text)
        if tag in (' ', '+'):
            new.append(text)
    return path, '\n'.join(old), '\n'.join(new)


def apply(copy, path, old, new):
    """Replace `old` in the file, indented as it is there (mutmut shows the function dedented)."""
    f = copy / path
    text = f.read_text()
    first = old.splitlines()[0]
    for indent in ('', '    ', '        '):
        o = '\n'.join(indent + line if line else line for line in old.splitlines())
        if text.count(o) == 1:
            n = '\n'.join(indent + line if line else line for line in new.splitlines())
            return text, text.replace(o, n)
    raise ValueError(f'cannot place the mutant in {path} (its context occurs 0 or several times): {first!r}')


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('names', nargs='*')
    ap.add_argument('--module', help='every survivor of this file (path in the repository)')
    ap.add_argument('--tests', nargs='+', required=True)
    ap.add_argument('--workdir', default='/tmp/dob_mutation', help="the mutation run's folder")
    ap.add_argument('--copy', default='/tmp/dob_mutation_check', help='scratch copy of the checkout')
    a = ap.parse_args(argv)
    work = Path(a.workdir)
    names = list(a.names) + (survivors(work, a.module) if a.module else [])
    if not names:
        sys.exit('no mutants given (names or --module)')
    copy = Path(a.copy)
    shutil.rmtree(copy, ignore_errors=True)
    files = subprocess.run(['git', 'ls-files', '-co', '--exclude-standard'], cwd=ROOT, check=True,
                           capture_output=True, text=True).stdout.split()
    for rel in files:
        if (ROOT / rel).is_file():
            (copy / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / rel, copy / rel)
    survived = 0
    for name in names:
        path, old, new = change_of(work, name)
        try:
            original, mutated = apply(copy, path, old, new)
        except ValueError as exc:
            print(f'UNPLACED {name}: {exc}', flush=True)
            continue
        (copy / path).write_text(mutated)
        try:
            p = subprocess.run([sys.executable, '-m', 'pytest', '-x', '-q', '-p', 'no:cacheprovider', *a.tests],
                               cwd=copy, capture_output=True, text=True, timeout=900)
        finally:
            (copy / path).write_text(original)
        killed = p.returncode == 1
        survived += not killed
        print(f"{'KILLED  ' if killed else 'SURVIVED'} {name}" + ('' if killed or p.returncode == 0 else
                                                                  f' (pytest exit {p.returncode})'), flush=True)
    print(f'{len(names) - survived} killed, {survived} survived of {len(names)}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
