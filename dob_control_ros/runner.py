"""Scenario runner: our stand-in for a launch file (``launch`` is not installable here).

    python -m dob_control_ros.runner run wmr_dob2_harmonic_n80 [--duration 20]
    python -m dob_control_ros.runner suite [scenario ...]      # several runs + comparison table
    python -m dob_control_ros.runner list

``run`` merges the scenario file over its base file into one ROS 2 parameter file
(``<run_dir>/params.yaml``), starts the recorder, then every node of the scenario as its own OS
process (``python -m <module> --ros-args --params-file <run_dir>/params.yaml``), shows progress,
stops everything after the scenario's duration (or at Ctrl-C), closes the bag, and runs the
offline checks on it. Processes get their own session so a terminal Ctrl-C reaches only the
runner, which then stops the nodes first and the recorder last: nothing in flight is lost.
"""
import argparse
import copy
import datetime
import fnmatch
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import yaml

from dob_control_ros.nodes.common import READY_MARK, SIM_DONE_MARK
from dob_control_ros.wmr_interface import TOPIC_TYPES

PACKAGE = 'dob_control_ros'
RUNNER_SECTION = 'scenario_runner'

# Executable name (as in setup.py console_scripts) -> module run with `python -m`.
# Scenario node name -> module. A module may run under several names (the two-link master and slave
# plants are both el_plant); the runner renames the node (-r __node:=<name>) so that its section of the
# parameter file is the one with that name.
NODE_MODULES = {
    'virtual_leader': 'sim_nodes.virtual_leader',
    'wmr_plant': 'sim_nodes.wmr_plant',
    'drmpc_controller': 'dob_control_ros.nodes.drmpc_controller',
    'phantom_plant': 'sim_nodes.el_plant',
    'arm_plant': 'sim_nodes.el_plant',
    'arm_controller': 'dob_control_ros.nodes.cnric_controller',
    'phantom_controller': 'dob_control_ros.nodes.ctc_controller',
    'master_plant': 'sim_nodes.el_plant',
    'slave_plant': 'sim_nodes.el_plant',
    'master_controller': 'dob_control_ros.nodes.teleop_controller',
    'slave_controller': 'dob_control_ros.nodes.teleop_controller',
    'operator_environment': 'sim_nodes.operator_environment',
}
RECORDER_MODULE = 'dob_control_ros.nodes.recorder_node'
DEFAULT_RECORD_TOPICS = sorted(TOPIC_TYPES) + ['/rosout']
READY_TIMEOUT_S = 60.0


def config_dir() -> Path:
    here = Path(__file__).resolve().parents[1] / 'config'
    if here.is_dir():
        return here
    from ament_index_python.packages import get_package_share_directory
    return Path(get_package_share_directory(PACKAGE)) / 'config'


def repo_bags_dir() -> Path:
    return Path(os.environ.get('DOB_BAGS_DIR', Path(__file__).resolve().parents[1] / 'bags'))


def deep_merge(base, over):
    out = copy.deepcopy(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = deep_merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def scenario_path(name) -> Path:
    p = Path(name)
    if p.suffix == '.yaml' and p.is_file():
        return p
    p = config_dir() / f'{name}.yaml'
    if not p.is_file():
        raise SystemExit(f'unknown scenario {name!r}: no {p}; `list` shows the scenarios')
    return p


def load_scenario(name):
    """Effective parameters: the base file (if named) overlaid by the scenario file."""
    path = scenario_path(name)
    with open(path) as f:
        scen = yaml.safe_load(f) or {}
    runner = scen.get(RUNNER_SECTION, {}).get('ros__parameters')
    if runner is None:
        raise SystemExit(f'{path}: missing {RUNNER_SECTION}: ros__parameters: section')
    params = deep_merge(_load_bases(path, scen), scen)
    params[RUNNER_SECTION]['ros__parameters']['scenario'] = path.stem
    return params


def _load_bases(path, scen, depth=0):
    """The chain of `base` files under a scenario file, merged (a base may name its own base)."""
    base_name = scen.get(RUNNER_SECTION, {}).get('ros__parameters', {}).get('base')
    if not base_name:
        return {}
    if depth > 10:
        raise SystemExit(f'{path}: more than 10 nested base files (a cycle?)')
    base_path = path.parent / base_name
    with open(base_path) as f:
        base = yaml.safe_load(f) or {}
    merged = deep_merge(_load_bases(base_path, base, depth + 1), base)
    merged.get(RUNNER_SECTION, {}).get('ros__parameters', {}).pop('compare', None)   # a base's comparisons are its own
    return merged


def list_scenarios():
    out = []
    for p in sorted(config_dir().glob('*.yaml')):
        with open(p) as f:
            d = yaml.safe_load(f) or {}
        r = d.get(RUNNER_SECTION, {}).get('ros__parameters', {})
        # A scenario names its base; the base files themselves are not runs, nor are intermediate bases
        # (abstract: true), which hold what several scenarios share.
        if 'base' in r and not r.get('abstract', False):
            out.append((p.stem, r.get('description', '')))
    return out


def ros_env(domain_id=None):
    env = dict(os.environ)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')  # DDS stays on this machine
    if domain_id is not None:
        env['ROS_DOMAIN_ID'] = str(domain_id)
    env['PYTHONUNBUFFERED'] = '1'
    root = str(Path(__file__).resolve().parents[1])
    env['PYTHONPATH'] = root + (os.pathsep + env['PYTHONPATH'] if env.get('PYTHONPATH') else '')
    return env


class Proc:
    """One child process with its log file."""

    def __init__(self, name, argv, log_path, env):
        self.name = name
        self.log_path = log_path
        self.log = open(log_path, 'w')
        self.popen = subprocess.Popen(argv, stdout=self.log, stderr=subprocess.STDOUT, env=env,
                                      start_new_session=True)

    def alive(self):
        return self.popen.poll() is None

    def ready(self):
        """The node printed its ready line (nodes/common.py run_node)."""
        return self._printed(READY_MARK)

    def sim_done(self):
        """A plant with sim_duration_s printed that its simulated time reached it."""
        return self._printed(SIM_DONE_MARK)

    def _printed(self, mark):
        try:
            return mark in Path(self.log_path).read_text()
        except OSError:
            return False

    def move_log(self, path):
        os.rename(self.log_path, path)
        self.log_path = path

    def stop(self, timeout=10.0):
        """SIGINT, then SIGKILL if it does not exit in time. Returns the exit code."""
        if self.alive():
            self.popen.send_signal(signal.SIGINT)
            try:
                self.popen.wait(timeout)
            except subprocess.TimeoutExpired:
                self.popen.kill()
                self.popen.wait()
        self.log.close()
        return self.popen.returncode

    def last_json(self):
        """The JSON line a node prints on exit (published / recorded counts), or {}."""
        try:
            lines = Path(self.log_path).read_text().splitlines()
        except OSError:
            return {}
        for line in reversed(lines):
            line = line.strip()
            if line.startswith('{') and line.endswith('}'):
                try:
                    return json.loads(line)
                except ValueError:
                    continue
        return {}

    def tail(self, n=15):
        try:
            return '\n'.join(Path(self.log_path).read_text().splitlines()[-n:])
        except OSError:
            return ''


class Interrupted(Exception):
    pass


def _on_signal(signum, frame):
    raise Interrupted()


def sim_duration_nodes(params):
    """The node sections with a simulated duration (plants with sim_duration_s > 0): the run ends once they all
    reached it (duration_s is then the wall-clock cap)."""
    return [n for n, sec in params.items() if n != RUNNER_SECTION and isinstance(sec, dict)
            and float((sec.get('ros__parameters') or {}).get('sim_duration_s', 0.0) or 0.0) > 0.0]


def run_scenario(name, duration=None, bags_dir=None, plots=True, domain_id=None, quiet=False,
                 overrides=None, sim_duration=None):
    """Run one scenario end to end; returns the report dict (also written to <run_dir>/report.json).

    duration: wall-clock seconds (the cap, for scenarios whose plants have a simulated duration); sim_duration:
    the simulated seconds for every node section that declares sim_duration_s."""
    from dob_control_ros.bag.checks import run_checks

    params = load_scenario(name)
    if overrides:
        params = deep_merge(params, overrides)
    runner = params[RUNNER_SECTION]['ros__parameters']
    scenario = runner['scenario']
    if duration is not None:
        runner['duration_s'] = float(duration)
    duration = float(runner['duration_s'])
    sim_nodes = sim_duration_nodes(params)
    if sim_duration is not None:
        if not sim_nodes:
            raise SystemExit(f'scenario {scenario}: no node has a simulated duration (sim_duration_s)')
        for n in sim_nodes:
            params[n]['ros__parameters']['sim_duration_s'] = float(sim_duration)
    stamp = datetime.datetime.now().strftime('%Y%m%d_%H%M%S')
    bags_dir = Path(bags_dir) if bags_dir else repo_bags_dir()
    run_dir = bags_dir / f'{scenario}_{stamp}'
    n = 1
    while run_dir.exists():
        n += 1
        run_dir = bags_dir / f'{scenario}_{stamp}_{n}'
    bags_dir.mkdir(parents=True, exist_ok=True)
    params_file = run_dir / 'params.yaml'
    if domain_id is None:
        domain_id = int(os.environ.get('ROS_DOMAIN_ID', os.getpid() % 100 + 100))
    env = ros_env(domain_id)
    say = (lambda *a: None) if quiet else (lambda *a: print(*a, flush=True))

    nodes = list(runner['nodes'])
    topics = list(runner.get('record_topics', DEFAULT_RECORD_TOPICS))
    say(f'scenario {scenario}: {runner.get("description", "")}')
    sim_s = {float(params[n]['ros__parameters']['sim_duration_s']) for n in sim_nodes}
    say(f'  run folder {run_dir}  (ROS_DOMAIN_ID={domain_id}, '
        + (f'{duration:g} s)' if not sim_nodes else f"{'/'.join(f'{v:g}' for v in sorted(sim_s))} s simulated, "
           f'at most {duration:g} s)'))

    old_int = signal.signal(signal.SIGINT, _on_signal)
    old_term = signal.signal(signal.SIGTERM, _on_signal)
    procs, recorder = [], None
    interrupted = False
    failures = {}
    try:
        recorder = Proc('mcap_recorder', [sys.executable, '-m', RECORDER_MODULE, '--ros-args', '-p',
                                          f'output_dir:={run_dir}', '-p',
                                          'topics:=[' + ','.join(f"'{t}'" for t in topics) + ']',
                                          '-p', f"executor:={runner.get('recorder_executor', 'single')}"],
                        bags_dir / f'.{run_dir.name}.recorder.log', env)
        t_wait = time.monotonic()
        while not list(run_dir.glob('*.mcap')):
            if not recorder.alive():
                raise RuntimeError(f'recorder exited at start:\n{recorder.tail()}')
            if time.monotonic() - t_wait > 30.0:
                raise RuntimeError('recorder did not open a bag within 30 s')
            time.sleep(0.05)
        # The recorder creates the bag folder (it refuses an existing one, as rosbag2 does); the
        # run's other files go in beside the bag once it exists. The open log moves with rename.
        (run_dir / 'logs').mkdir()
        recorder.move_log(run_dir / 'logs' / 'mcap_recorder.log')
        with open(params_file, 'w') as f:
            yaml.safe_dump(params, f, sort_keys=False)
        # Start the nodes in the listed order, each once the previous one is ready (constructed,
        # parameters accepted, solver built), so the plant and the leader start moving only when
        # the controller can act: scenario time 0 is when the last node is ready.
        for node in nodes:
            if node not in NODE_MODULES:
                raise SystemExit(f'scenario {scenario}: unknown node {node!r}; known: {sorted(NODE_MODULES)}')
            proc = Proc(node, [sys.executable, '-m', NODE_MODULES[node], '--ros-args', '-r', f'__node:={node}',
                               '--params-file', str(params_file)], run_dir / 'logs' / f'{node}.log', env)
            procs.append(proc)
            t_wait = time.monotonic()
            while not proc.ready():
                if not proc.alive():
                    break   # reported as a node failure below
                if time.monotonic() - t_wait > READY_TIMEOUT_S:
                    raise RuntimeError(f'{node} not ready within {READY_TIMEOUT_S:g} s:\n{proc.tail()}')
                time.sleep(0.05)
            say(f'  {node} ready ({time.monotonic() - t_wait:.1f} s)')
            # Let the recorder discover and subscribe to this node's topics before the next starts (a
            # late subscriber receives the publishers' whole history at once).
            gaps = runner.get('start_gaps_s')
            time.sleep(float(gaps[nodes.index(node)]) if isinstance(gaps, list) and len(gaps) == len(nodes)
                       else float(runner.get('start_gap_s', 0.0)))
        t0 = time.monotonic()
        last_print = -1.0
        t_fail = None
        failure_grace = float(runner.get('failure_grace_s', 2.0))
        while True:
            elapsed = time.monotonic() - t0
            alive = [p for p in procs if p.alive()]
            if len(alive) < len(procs):
                for p in procs:
                    if not p.alive() and p.name not in failures:
                        failures[p.name] = p.popen.returncode
                        say(f'\n  {p.name} exited with code {p.popen.returncode}: stopping the run in '
                            f'{failure_grace:g} s (the bag records how the others react)')
                        t_fail = t_fail or time.monotonic()
                if time.monotonic() - t_fail >= failure_grace:
                    break
            if elapsed >= duration:
                break
            waiting = [p for p in procs if p.name in sim_nodes]
            if waiting and all(p.sim_done() for p in waiting):
                break
            if elapsed - last_print >= (1.0 if sys.stdout.isatty() else 5.0):
                last_print = elapsed
                line = (f'  t = {elapsed:5.1f} / {duration:g} s | nodes alive {len(alive)}/{len(procs)}'
                        f' | recorder {"up" if recorder.alive() else "DOWN"}')
                if sys.stdout.isatty() and not quiet:
                    print('\r' + line, end='', flush=True)
                else:
                    say(line)
            time.sleep(0.05)
        if sys.stdout.isatty() and not quiet:
            print()
    except Interrupted:
        interrupted = True
        say('\ninterrupted: stopping nodes, closing the bag')
    finally:
        # Ignore further Ctrl-C while shutting down: the nodes in listed order, then the recorder.
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        # Listed order (the WMR and PHANToM scenarios list the controller first); stop_order: reverse
        # for scenarios that start the plants first and must stop the controllers first.
        ordered = procs[::-1] if runner.get('stop_order', 'same') == 'reverse' else procs
        exit_codes = {p.name: p.stop() for p in ordered}
        time.sleep(0.3)
        rec_code = recorder.stop() if recorder else None
        signal.signal(signal.SIGINT, old_int)
        signal.signal(signal.SIGTERM, old_term)
    for name, code in exit_codes.items():
        if code not in (0, None) and name not in failures:
            failures[name] = code

    published = {}
    for p in procs:
        for topic, cnt in p.last_json().get('published', {}).items():
            published[topic] = published.get(topic, 0) + cnt
    recorded = recorder.last_json().get('recorded', {}) if recorder else {}
    # Only the recorded topics can be dropped (a scenario may leave a high-rate topic out of the bag).
    dropped = {t: published[t] - recorded.get(t, 0) for t in published
               if published[t] > recorded.get(t, 0) and (t in topics or topics == DEFAULT_RECORD_TOPICS)}

    # What only the runner knows goes to runner_metrics.json, which run_checks merges, so a later
    # `offline_check <run_dir>` gives the same verdict as this run.
    extra = {'dropped_messages': sum(dropped.values()), 'node_failures': len(failures),
             'recorder_exit_code': rec_code,
             # 1: every plant with a simulated duration reached it (0: the wall-clock cap or a stop came first)
             'sim_duration_reached': (int(all(p.sim_done() for p in procs if p.name in sim_nodes))
                                      if sim_nodes else None)}
    with open(run_dir / 'runner_metrics.json', 'w') as f:
        json.dump(extra, f)
    report = run_checks(run_dir, plots=plots)
    report['published'] = published
    report['params'] = params
    report['run_dir'] = str(run_dir)
    report['recorded'] = recorded
    report['dropped_by_topic'] = dropped
    report['exit_codes'] = {**exit_codes, 'mcap_recorder': rec_code}
    report['node_failures'] = {k: {'exit_code': v, 'log_tail': next(p.tail() for p in procs if p.name == k)}
                               for k, v in failures.items()}
    report['interrupted'] = interrupted
    report['passed'] = all(c['passed'] for c in report['checks']) and not interrupted
    with open(run_dir / 'report.json', 'w') as f:
        json.dump(report, f, indent=2, default=_json_default)
    if not quiet:
        print_summary(report, run_dir)
    return report


def _json_default(o):
    try:
        return float(o)
    except (TypeError, ValueError):
        return str(o)


def fmt(v):
    if isinstance(v, float):
        if math.isnan(v):
            return 'nan'
        return f'{v:.4g}'
    return str(v)


def print_summary(report, run_dir):
    print(f"\n{'check':<40} {'value':>12} {'':2} {'threshold':>10}  result")
    for section, title in (('checks', None), ('timing_checks', 'timing (wall clock: reported, not part of the verdict)')):
        if title and report.get(section):
            print(title)
        for c in report.get(section, []):
            print(f"{c['name']:<40} {fmt(c['value']):>12} {c['op']:2} {fmt(c['threshold']):>10}  "
                  f"{'PASS' if c['passed'] else 'FAIL'}")
    for name, info in report.get('node_failures', {}).items():
        print(f'\nnode {name} exited with code {info["exit_code"]}; log tail:\n{info["log_tail"]}')
    m = report.get('metrics', {})
    key = [('tracking RMS [m]', 'tracking_rms_m', 1.0), ('d-estimation RMS / amplitude', 'estimation_rms_ratio', 1.0),
           ('solve p50 [ms]', 'solve_time_p50_s', 1e3), ('solve p99 [ms]', 'solve_time_p99_s', 1e3),
           ('control rate [Hz]', 'control_rate_hz', 1.0), ('fallbacks', 'fallback_total', 1)]
    if 'mode' in m and 'e_nr_max_abs' in m:      # the C-NRIC arm (seed 001)
        key = [('peak contact force [N]', 'contact_force_peak_n', 1.0), ('peak |tau_a| [N m]', 'tau_a_peak', 1.0),
               ('max |e_nr| [rad]', 'e_nr_max_abs', 1.0), ('worst RMS q_r - q_d [rad]', 'tracking_rms_worst_joint', 1.0),
               ('solve p99 [us]', 'solve_time_p99_s', 1e6), ('control rate [Hz]', 'control_rate_hz', 1.0),
               ('on time', 'control_on_time_fraction', 1.0)]
    print('\n' + ' | '.join(f'{label} {fmt(m[k] * scale) if isinstance(m.get(k), (int, float)) else "-"}'
                            for label, k, scale in key))
    timing = ('' if not report.get('timing_checks') else
              '  (timing met)' if report.get('timing_passed') else '  (timing missed: see above)')
    print(f"\n{'PASSED' if report['passed'] else 'FAILED'}: {report.get('scenario')}{timing}")
    print(f'  bag     {run_dir}')
    print(f'  report  {run_dir / "report.json"}')
    if report.get('plots'):
        print(f'  plots   {run_dir / Path(report["plots"][0]).parent}')


SUITE_COLUMNS = [('tracking_rms_m', 'RMS pos. err. [m]'), ('estimation_rms_ratio', 'RMS d-est. err. / ampl.'),
                 ('constraint_violations', 'input-set violations'), ('solve_time_p50_s', 'solve p50 [ms]'),
                 ('solve_time_p99_s', 'solve p99 [ms]'), ('feasibility_active_fraction', 'feas. active')]


def run_suite(names=None, duration=None, bags_dir=None, plots=True, sim_duration=None):
    """Run scenarios (all, or the given names / shell patterns like 'el_phantom_*') and tabulate."""
    known = [n for n, _ in list_scenarios()]
    if names:
        picked = [n for n in known if any(fnmatch.fnmatch(n, pat) for pat in names)]
        unknown = [pat for pat in names if not any(fnmatch.fnmatch(n, pat) for n in known)]
        if unknown:
            raise SystemExit(f'no scenario matches {unknown}; known: {known}')
        names = picked
    else:
        names = known
    reports = {}
    for name in names:
        has_sim = bool(sim_duration_nodes(load_scenario(name)))
        reports[name] = run_scenario(name, duration=duration, bags_dir=bags_dir, plots=plots,
                                     sim_duration=sim_duration if has_sim else None)
    comparisons = compare_reports(reports)
    rows = []
    from dob_control_ros.bag.arm_checks import arm_table
    from dob_control_ros.bag.el_checks import _system, phantom_tables, teleop_table, verdict_cell
    for name, rep in reports.items():
        if _system(rep) != 'wmr':
            continue
        m = rep['metrics']
        row = {'scenario': name, 'passed': rep['passed'], 'verdict': verdict_cell(rep)}
        for key, _ in SUITE_COLUMNS:
            row[key] = m.get(key)
        row['improvement_vs_baseline'] = comparisons.get(name, {}).get('value')
        rows.append(row)
    md = suite_markdown(rows, comparisons) if rows else ''
    md += '\n'.join(t for t in (phantom_tables(reports), teleop_table(reports), arm_table(reports)) if t)
    md += '\n' + comparisons_markdown(comparisons)
    out = (Path(bags_dir) if bags_dir else repo_bags_dir()) / f'suite_{datetime.datetime.now():%Y%m%d_%H%M%S}'
    out.mkdir(parents=True, exist_ok=True)
    (out / 'summary.md').write_text(md)
    with open(out / 'summary.json', 'w') as f:
        json.dump({'rows': rows, 'comparisons': comparisons,
                   'runs': {n: r.get('run_dir') for n, r in reports.items()}}, f, indent=2, default=_json_default)
    print('\n' + md)
    print(f'suite summary: {out}/summary.md')
    ok = all(r['passed'] for r in reports.values()) and all(c['passed'] for c in comparisons.values())
    return ok, rows, comparisons


def _comparisons_of(comp):
    """A scenario's compare section -> [(label, baseline, metric, min_ratio)].

    Either the wheeled-robot form {baseline, min_tracking_improvement} (metric tracking_rms_m), or
    named entries {label: {baseline, metric, min_ratio}} (a ROS parameter file cannot hold a list of maps).
    """
    if 'baseline' in comp:
        return [('tracking', comp['baseline'], 'tracking_rms_m', float(comp.get('min_tracking_improvement', 1.0)))]
    return [(label, c['baseline'], c.get('metric', 'tracking_rms_m'), float(c.get('min_ratio', 1.0)))
            for label, c in comp.items() if isinstance(c, dict)]


def compare_reports(reports):
    """Cross-run checks: baseline metric / our metric >= min_ratio, per compare entry of a scenario.

    Returns {scenario: {'value', 'threshold', 'passed', 'baseline', 'entries': [...]}} where value and
    threshold are those of the first entry (the suite table's column) and passed covers all entries.
    """
    out = {}
    for name, rep in reports.items():
        comp = rep.get('params', {}).get(RUNNER_SECTION, {}).get('ros__parameters', {}).get('compare')
        if not comp:
            continue
        entries = []
        for label, base, metric, need in _comparisons_of(comp):
            if base not in reports:
                entries.append({'label': label, 'baseline': base, 'metric': metric, 'value': None,
                                'threshold': need, 'passed': False, 'why': 'baseline not run'})
                continue
            ours = rep['metrics'].get(metric)
            theirs = reports[base]['metrics'].get(metric)
            ratio = theirs / ours if ours and theirs is not None else None
            # A ratio against a baseline run that failed its own checks proves nothing.
            base_ok = bool(reports[base].get('passed'))
            entries.append({'label': label, 'baseline': base, 'metric': metric, 'value': ratio,
                            'threshold': need, 'baseline_passed': base_ok,
                            'passed': ratio is not None and ratio >= need and base_ok})
        if entries:
            first = entries[0]
            out[name] = {'baseline': first['baseline'], 'value': first['value'], 'threshold': first['threshold'],
                         'passed': all(e['passed'] for e in entries), 'entries': entries}
    return out


def comparisons_markdown(comparisons):
    lines = ['Cross-run comparisons (baseline metric / ours >= min_ratio; the baseline run must pass its checks)',
             '', '| scenario | vs | metric | ratio | need | baseline checks | result |', '|---|---|---|---|---|---|---|']
    for name, c in comparisons.items():
        for e in c.get('entries', []):
            lines.append(f"| {name} | {e['baseline']} | {e['metric']} | {fmt(e['value']) if e['value'] is not None else '-'} "
                         f"| {fmt(e['threshold'])} | {'PASS' if e.get('baseline_passed') else 'FAIL'} "
                         f"| {'PASS' if e['passed'] else 'FAIL'} |")
    return '\n'.join(lines) + '\n'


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


def main(argv=None):
    ap = argparse.ArgumentParser(prog='scenario_runner', description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest='cmd', required=True)
    r = sub.add_parser('run', help='run one scenario end to end')
    r.add_argument('scenario')
    s = sub.add_parser('suite', help='run several scenarios and compare them')
    s.add_argument('scenarios', nargs='*')
    for p in (r, s):
        p.add_argument('--duration', type=float, help='override the scenario duration [s] (wall clock; the cap '
                                                        'for scenarios with a simulated duration)')
        p.add_argument('--sim-duration', type=float, help='simulated duration [s] of scenarios whose plants '
                                                           'declare one (sim_duration_s)')
        p.add_argument('--bags-dir', help='where run folders go (default: bags/)')
        p.add_argument('--no-plots', action='store_true')
    r.add_argument('--domain-id', type=int)
    sub.add_parser('list', help='list the scenarios in config/')
    a = ap.parse_args(argv)
    if a.cmd == 'list':
        for name, desc in list_scenarios():
            print(f'{name:<36} {desc}')
        return 0
    if a.cmd == 'run':
        rep = run_scenario(a.scenario, a.duration, a.bags_dir, not a.no_plots, a.domain_id, sim_duration=a.sim_duration)
        return 0 if rep['passed'] else 1
    ok, _, _ = run_suite(a.scenarios, a.duration, a.bags_dir, not a.no_plots, sim_duration=a.sim_duration)
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())
