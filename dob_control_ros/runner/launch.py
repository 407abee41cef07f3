"""One scenario end to end: the recorder, then the nodes in order (each its own OS process), supervision until
the duration, the simulated duration or a node failure, an orderly stop (nodes first, recorder last: nothing
in flight is lost), then the offline checks on the bag."""
import datetime
import json
import os
import signal
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from dob_control_ros import systems
from dob_control_ros.evaluation.report import fmt
from dob_control_ros.runner.process import Proc, ros_env
from dob_control_ros.runner.scenario import RUNNER_SECTION, deep_merge, load_scenario, repo_bags_dir, \
    sim_duration_nodes

RECORDER_MODULE = 'dob_control_ros.nodes.recorder_node'
READY_TIMEOUT_S = 60.0


class Interrupted(Exception):
    pass


def _on_signal(signum, frame):
    raise Interrupted()


def json_default(o):
    try:
        return float(o)
    except (TypeError, ValueError):
        return str(o)


@dataclass
class Run:
    """What one run needs and collects: the effective parameters, where it goes, its processes."""
    params: dict
    run_dir: Path
    bags_dir: Path
    env: dict
    duration: float
    sim_nodes: list
    topics: list
    say: object
    procs: list = field(default_factory=list)
    recorder: object = None
    failures: dict = field(default_factory=dict)
    interrupted: bool = False
    exit_codes: dict = field(default_factory=dict)
    rec_code: object = None

    @property
    def runner(self):
        return self.params[RUNNER_SECTION]['ros__parameters']


def default_record_topics(params):
    """The topic map of the scenario kind (its registry entry) plus /rosout; [] (every topic) for a kind
    without one."""
    _, kind = systems.scenario_kind(str(params[RUNNER_SECTION]['ros__parameters'].get('system', 'wmr')))
    return sorted(systems.resolve(kind.record_topics)) + ['/rosout'] if kind.record_topics else []


def prepare(name, duration, bags_dir, domain_id, quiet, overrides, sim_duration):
    """The effective parameters and the run folder's name (not created yet: the recorder creates it)."""
    params = load_scenario(name)
    if overrides:
        params = deep_merge(params, overrides)
    runner = params[RUNNER_SECTION]['ros__parameters']
    if duration is not None:
        runner['duration_s'] = float(duration)
    sim_nodes = sim_duration_nodes(params)
    if sim_duration is not None:
        if not sim_nodes:
            raise SystemExit(f"scenario {runner['scenario']}: no node has a simulated duration (sim_duration_s)")
        for n in sim_nodes:
            params[n]['ros__parameters']['sim_duration_s'] = float(sim_duration)
    stamp = datetime.datetime.now().strftime('%Y%m%d_%H%M%S')
    bags_dir = Path(bags_dir) if bags_dir else repo_bags_dir()
    run_dir = bags_dir / f"{runner['scenario']}_{stamp}"
    n = 1
    while run_dir.exists():
        n += 1
        run_dir = bags_dir / f"{runner['scenario']}_{stamp}_{n}"
    bags_dir.mkdir(parents=True, exist_ok=True)
    if domain_id is None:
        domain_id = int(os.environ.get('ROS_DOMAIN_ID', os.getpid() % 100 + 100))
    topics = runner.get('record_topics')
    say = (lambda *a: None) if quiet else (lambda *a: print(*a, flush=True))
    run = Run(params, run_dir, bags_dir, ros_env(domain_id), float(runner['duration_s']), sim_nodes,
              list(topics) if topics else default_record_topics(params), say)
    sim_s = {float(params[n]['ros__parameters']['sim_duration_s']) for n in sim_nodes}
    say(f"scenario {runner['scenario']}: {runner.get('description', '')}")
    say(f'  run folder {run_dir}  (ROS_DOMAIN_ID={domain_id}, '
        + (f'{run.duration:g} s)' if not sim_nodes else f"{'/'.join(f'{v:g}' for v in sorted(sim_s))} s simulated, "
           f'at most {run.duration:g} s)'))
    return run


def start_recorder(run):
    """The recorder first; the run's other files go in beside the bag once it exists (the recorder creates
    the bag folder and refuses an existing one, as rosbag2 does). The open log moves with rename."""
    topics = ['-p', 'topics:=[' + ','.join(f"'{t}'" for t in run.topics) + ']'] if run.topics else []
    run.recorder = Proc('mcap_recorder', [sys.executable, '-m', RECORDER_MODULE, '--ros-args', '-p',
                                          f'output_dir:={run.run_dir}', *topics,
                                          '-p', f"executor:={run.runner.get('recorder_executor', 'single')}"],
                        run.bags_dir / f'.{run.run_dir.name}.recorder.log', run.env)
    t_wait = time.monotonic()
    while not list(run.run_dir.glob('*.mcap')):
        if not run.recorder.alive():
            raise RuntimeError(f'recorder exited at start:\n{run.recorder.tail()}')
        if time.monotonic() - t_wait > 30.0:
            raise RuntimeError('recorder did not open a bag within 30 s')
        time.sleep(0.05)
    (run.run_dir / 'logs').mkdir()
    run.recorder.move_log(run.run_dir / 'logs' / 'mcap_recorder.log')
    with open(run.run_dir / 'params.yaml', 'w') as f:
        yaml.safe_dump(run.params, f, sort_keys=False)


CONTAINER_MODULE = 'dob_control_ros.nodes.container'
CONTAINER_NAME = 'container'


def start_nodes(run):
    """The nodes in the listed order, each once the previous one is ready (constructed, parameters accepted,
    solver built), so the plant and the leader start moving only when the controller can act: scenario
    time 0 is when the last node is ready. The nodes of ``composed`` run in one process (nodes/container.py),
    started where the first of them is listed."""
    modules = systems.node_modules()
    nodes = list(run.runner['nodes'])
    composed = list(run.runner.get('composed') or [])
    gaps = run.runner.get('start_gaps_s')
    params_file = str(run.run_dir / 'params.yaml')
    for node in nodes:
        if node not in modules:
            raise SystemExit(f"scenario {run.runner['scenario']}: unknown node {node!r}; known: {sorted(modules)}")
        if node in composed[1:]:
            continue                  # started with the first member of the composed process
        if node in composed:
            proc = Proc(CONTAINER_NAME, [sys.executable, '-m', CONTAINER_MODULE, '--params-file', params_file,
                                         '--nodes', ','.join(composed)],
                        run.run_dir / 'logs' / f'{CONTAINER_NAME}.log', run.env, members=composed)
        else:
            proc = Proc(node, [sys.executable, '-m', modules[node], '--ros-args', '-r', f'__node:={node}',
                               '--params-file', params_file],
                        run.run_dir / 'logs' / f'{node}.log', run.env)
        run.procs.append(proc)
        t_wait = time.monotonic()
        while not proc.ready():
            if not proc.alive():
                break   # reported as a node failure
            if time.monotonic() - t_wait > READY_TIMEOUT_S:
                raise RuntimeError(f'{proc.name} not ready within {READY_TIMEOUT_S:g} s:\n{proc.tail()}')
            time.sleep(0.05)
        proc.ready_s = time.monotonic() - t_wait      # exec to ready (benchmarks/bench_node_footprint.py)
        run.say(f"  {proc.name}{' (' + ', '.join(proc.members) + ')' if len(proc.members) > 1 else ''} "
                f'ready ({proc.ready_s:.1f} s)')
        # Let the recorder discover and subscribe to this node's topics before the next starts (a late
        # subscriber receives the publishers' whole history at once).
        time.sleep(float(gaps[nodes.index(node)]) if isinstance(gaps, list) and len(gaps) == len(nodes)
                   else float(run.runner.get('start_gap_s', 0.0)))


def _sim_done(run):
    """Every plant with a simulated duration has reached it (in whichever process it runs)."""
    return all(p.sim_done(n) for p in run.procs for n in p.members if n in run.sim_nodes)


def _note_failures(run, t_fail, grace):
    """Record nodes that exited; the time of the first failure (the run stops `grace` s after it)."""
    for p in run.procs:
        if not p.alive() and p.name not in run.failures:
            run.failures[p.name] = p.popen.returncode
            run.say(f'\n  {p.name} exited with code {p.popen.returncode}: stopping the run in {grace:g} s '
                    '(the bag records how the others react)')
            t_fail = t_fail or time.monotonic()
    return t_fail


def supervise(run, quiet):
    """Until the duration, every simulated duration reached, or a node failure (plus a grace period)."""
    t0 = time.monotonic()
    last_print, t_fail = -1.0, None
    grace = float(run.runner.get('failure_grace_s', 2.0))
    tty = sys.stdout.isatty() and not quiet
    while True:
        elapsed = time.monotonic() - t0
        alive = [p for p in run.procs if p.alive()]
        if len(alive) < len(run.procs):
            t_fail = _note_failures(run, t_fail, grace)
            if time.monotonic() - t_fail >= grace:
                break
        if elapsed >= run.duration:
            break
        if run.sim_nodes and any(n in run.sim_nodes for p in run.procs for n in p.members) and _sim_done(run):
            break
        if elapsed - last_print >= (1.0 if tty else 5.0):
            last_print = elapsed
            line = (f'  t = {elapsed:5.1f} / {run.duration:g} s | nodes alive {len(alive)}/{len(run.procs)}'
                    f' | recorder {"up" if run.recorder.alive() else "DOWN"}')
            if tty:
                print('\r' + line, end='', flush=True)
            else:
                run.say(line)
        time.sleep(0.05)
    if tty:
        print()


STOP_LOOP_TIMEOUT_S = 5.0      # how long a node may take to end its loop after SIGINT before the next is stopped
RECORDER_CATCH_UP_S = 10.0     # how long the stop waits for the recorder to subscribe to every recorded topic


def wait_for_recorder(run, timeout=RECORDER_CATCH_UP_S):
    """Before the first node stops: wait until the recorder has subscribed to every recorded topic a node
    publishes. A run stopped early (Ctrl-C, a failure) can end before the recorder has discovered the last
    node's topics; its publishers' history reaches the recorder once it subscribes, but not after they exited
    (measured: a Ctrl-C 3 s after the last node started lost its 287 messages). Returns the topics still
    missing (reported as dropped if they had messages)."""
    if run.recorder is None or not run.recorder.alive():
        return set()
    deadline = time.monotonic() + timeout
    while True:
        wanted = {t for p in run.procs if p.alive() for t in p.published_topics()}
        wanted = {t for t in wanted if t in run.topics} if run.topics else wanted
        missing = wanted - run.recorder.subscribed_topics()
        if not missing or time.monotonic() >= deadline:
            return missing
        time.sleep(0.05)


def stop_all(run):
    """Nodes in listed order (stop_order: reverse for scenarios that start the plants first and must stop
    the controllers first), then the recorder. Each node gets SIGINT once the previous one's loop has ended
    (its stopping line), not once it has exited: their clean-ups overlap. A node's flush waits up to 1 s per
    publisher for readers that already left (the node stopped before it), which made the stops one after the
    other take 1.2-1.7 s each (measured)."""
    ordered = run.procs[::-1] if run.runner.get('stop_order', 'same') == 'reverse' else run.procs
    missing = wait_for_recorder(run)
    if missing:
        run.say(f'  the recorder never subscribed to {sorted(missing)} within {RECORDER_CATCH_UP_S:g} s')
    for p in ordered:
        p.interrupt()
        deadline = time.monotonic() + STOP_LOOP_TIMEOUT_S
        while p.alive() and not p.stopping() and time.monotonic() < deadline:
            time.sleep(0.01)
    run.exit_codes = {p.name: p.stop() for p in ordered}
    time.sleep(0.3)
    run.rec_code = run.recorder.stop() if run.recorder else None
    for name, code in run.exit_codes.items():
        if code not in (0, None) and name not in run.failures:
            run.failures[name] = code


def execute(run, quiet):
    """Recorder, nodes, supervision, stop; Ctrl-C stops the nodes and closes the bag."""
    old_int = signal.signal(signal.SIGINT, _on_signal)
    old_term = signal.signal(signal.SIGTERM, _on_signal)
    try:
        start_recorder(run)
        start_nodes(run)
        supervise(run, quiet)
    except Interrupted:
        run.interrupted = True
        run.say('\ninterrupted: stopping nodes, closing the bag')
    finally:
        # Ignore further Ctrl-C while shutting down.
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        stop_all(run)
        signal.signal(signal.SIGINT, old_int)
        signal.signal(signal.SIGTERM, old_term)


def runner_metrics(run):
    """What only the runner knows -> runner_metrics.json (run_checks merges it, so a later `offline_check
    <run_dir>` gives the same verdict). Returns (published, recorded, dropped) per topic."""
    published = {}
    for p in run.procs:
        for topic, cnt in p.last_json().get('published', {}).items():
            published[topic] = published.get(topic, 0) + cnt
    recorded = run.recorder.last_json().get('recorded', {}) if run.recorder else {}
    # Only the recorded topics can be dropped (a scenario may leave a high-rate topic out of the bag); with no
    # topic list the recorder takes every topic.
    dropped = {t: published[t] - recorded.get(t, 0) for t in published
               if published[t] > recorded.get(t, 0) and (t in run.topics or not run.topics)}
    extra = {'dropped_messages': sum(dropped.values()), 'node_failures': len(run.failures),
             'recorder_exit_code': run.rec_code,
             # 1: every plant with a simulated duration reached it (0: the wall-clock cap or a stop came first)
             'sim_duration_reached': (int(_sim_done(run))
                                      if run.sim_nodes else None)}
    with open(run.run_dir / 'runner_metrics.json', 'w') as f:
        json.dump(extra, f)
    return published, recorded, dropped


def run_scenario(name, duration=None, bags_dir=None, plots=True, domain_id=None, quiet=False,
                 overrides=None, sim_duration=None):
    """Run one scenario end to end; returns the report dict (also written to <run_dir>/report.json).

    duration: wall-clock seconds (the cap, for scenarios whose plants have a simulated duration); sim_duration:
    the simulated seconds for every node section that declares sim_duration_s."""
    from dob_control_ros.evaluation.checks import run_checks

    run = prepare(name, duration, bags_dir, domain_id, quiet, overrides, sim_duration)
    execute(run, quiet)
    published, recorded, dropped = runner_metrics(run)
    report = run_checks(run.run_dir, plots=plots)
    report.update({'published': published, 'params': run.params, 'run_dir': str(run.run_dir),
                   'recorded': recorded, 'dropped_by_topic': dropped,
                   'exit_codes': {**run.exit_codes, 'mcap_recorder': run.rec_code},
                   'node_failures': {k: {'exit_code': v, 'log_tail': next(p.tail() for p in run.procs if p.name == k)}
                                     for k, v in run.failures.items()},
                   'interrupted': run.interrupted})
    report['passed'] = all(c['passed'] for c in report['checks']) and not run.interrupted
    with open(run.run_dir / 'report.json', 'w') as f:
        json.dump(report, f, indent=2, default=json_default)
    if not quiet:
        print_summary(report, run.run_dir)
    return report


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
    _, kind = systems.scenario_kind(str(report['params'][RUNNER_SECTION]['ros__parameters'].get('system', 'wmr')))
    print('\n' + ' | '.join(f'{label} {fmt(m[k] * scale) if isinstance(m.get(k), (int, float)) else "-"}'
                            for label, k, scale in kind.summary))
    # Two verdicts: the physics (the checks: the run's verdict) and the wall-clock timing (reported): a run that
    # is right but late says so, and one that is on time but wrong fails.
    timing = ('timing not checked' if not report.get('timing_checks') else
              'timing met' if report.get('timing_passed') else 'timing MISSED (see above)')
    print(f"\n{'PASSED' if report['passed'] else 'FAILED'}: {report.get('scenario')}  "
          f"(physics {'pass' if report['passed'] else 'FAIL'}, {timing})")
    print(f'  bag     {run_dir}')
    print(f'  report  {run_dir / "report.json"}')
    if report.get('plots'):
        print(f'  plots   {run_dir / Path(report["plots"][0]).parent}')
