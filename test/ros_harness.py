"""launch_testing-style helpers: start real node processes, talk to them over DDS from the test
process through a probe node, stop them and check exit codes."""
import itertools
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

ROOT = Path(__file__).resolve().parents[1]
_counter = itertools.count()


def unique_domain_id():
    """A DDS domain per test (1..199), so tests and other runs on the machine never cross-talk."""
    return 1 + (os.getpid() * 7 + next(_counter) * 13) % 199


def node_env(domain_id):
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(domain_id)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['PYTHONUNBUFFERED'] = '1'
    env['PYTHONPATH'] = str(ROOT) + (os.pathsep + env['PYTHONPATH'] if env.get('PYTHONPATH') else '')
    return env


def ros_arg_value(v):
    if isinstance(v, bool):
        return 'true' if v else 'false'
    if isinstance(v, (list, tuple)):
        return '[' + ','.join(ros_arg_value(x) for x in v) + ']'
    if isinstance(v, float):
        return repr(v)
    return str(v)


def run_node_to_exit(module, params, extra_args=(), timeout=60):
    """Run a node that must refuse to start (bad parameters) in a domain of its own; its CompletedProcess."""
    argv = [sys.executable, '-m', module, '--ros-args', *extra_args]
    for k, v in params.items():
        argv += ['-p', f'{k}:={ros_arg_value(v)}']
    return subprocess.run(argv, capture_output=True, text=True, env=node_env(unique_domain_id()), cwd=str(ROOT),
                          timeout=timeout)


class NodeProcess:
    def __init__(self, module, domain_id, params=None, params_files=(), log_dir=None):
        argv = [sys.executable, '-m', module, '--ros-args']
        for f in params_files:
            argv += ['--params-file', str(f)]
        for k, v in (params or {}).items():
            argv += ['-p', f'{k}:={ros_arg_value(v)}']
        self.module = module
        self.log_path = Path(log_dir or '/tmp') / f'{module.split(".")[-1]}_{os.getpid()}_{next(_counter)}.log'
        self._log = open(self.log_path, 'w')
        self.popen = subprocess.Popen(argv, stdout=self._log, stderr=subprocess.STDOUT, env=node_env(domain_id),
                                      cwd=str(ROOT), start_new_session=True)

    def alive(self):
        return self.popen.poll() is None

    def wait(self, timeout):
        return self.popen.wait(timeout)

    def stop(self, sig=signal.SIGINT, timeout=15.0):
        if self.alive():
            self.popen.send_signal(sig)
            try:
                self.popen.wait(timeout)
            except subprocess.TimeoutExpired:
                self.popen.kill()
                self.popen.wait()
                raise AssertionError(f'{self.module} did not exit within {timeout} s of {sig!r}:\n{self.output()}')
        self._log.close()
        return self.popen.returncode

    def output(self):
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text()


class Probe:
    """An rclpy node in the test process, in its own context and DDS domain."""

    def __init__(self, domain_id, name='test_probe'):
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = Node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.received = {}

    def subscribe(self, msg_type, topic, qos=10):
        self.received[topic] = []
        self.node.create_subscription(msg_type, topic, lambda m, t=topic: self.received[t].append(m), qos)

    def spin_for(self, seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.01)

    def spin_until(self, predicate, timeout, every=None):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if every is not None:
                every()
            self.executor.spin_once(timeout_sec=0.01)
            if predicate():
                return True
        return False

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
