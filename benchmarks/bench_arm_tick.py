#!/usr/bin/env python3
"""Where a 2 kHz C-NRIC tick's time goes: the real plant and controller nodes (sim_nodes/el_plant.py,
systems/arm_cnric/cnric_controller.py) built from config/arm_free_cnric.yaml in this process, their hot
paths called directly and timed one by one with time.perf_counter. Prints figures, asserts nothing.

    .venv/bin/python benchmarks/bench_arm_tick.py [--ticks 8000] [--rounds 4] [--mode enr_bounds|torque_limit|both]

Per tick, in the order a state travels:
  plant.advance_to     RK4 over one 0.5 ms step (2 substeps x 4 stages: pinocchio ABA, friction, contact)
  plant.publish_state  the JointState filled and published (no reader: rclpy + DDS write cost without transport)
  serialize(js)        rclpy.serialization of that JointState (what a reader's deserialise costs alike)
  deserialize(js)
  controller.tick      the whole controller callback: checks, CnricLoop.step, telemetry row, command publish
  loop.step            inside it: the nominal robot, CTC, robust input and the QP
  qp.solve             inside that: ProxSuite's solve (the controller's own measurement)
Before/after: the friction law alone, and the plant step with the cuts undone (the numpy friction law, sin() in
every RK4 stage), in blocks alternated with the current code in the same process. Ends with one JSON line
holding every number.
"""
import argparse
import gc
import json
import math
import os
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))

import rclpy  # noqa: E402
import yaml  # noqa: E402
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from dob_control_ros.nodes.common import composed_node_options  # noqa: E402
from dob_control_ros.runner.scenario import load_scenario  # noqa: E402


def pct(samples):
    a = np.asarray(samples) * 1e6
    return {'p50_us': float(np.median(a)), 'p99_us': float(np.percentile(a, 99)), 'max_us': float(np.max(a))}


def build(mode, params_path):
    from sim_nodes.el_plant import ElPlant
    from dob_control_ros.systems.arm_cnric.cnric_controller import CnricController
    args = lambda name: ['--ros-args', '-r', f'__node:={name}', '--params-file', params_path,  # noqa: E731
                         '-p', f'mode:={mode}'] if name == 'arm_controller' else \
        ['--ros-args', '-r', f'__node:={name}', '--params-file', params_path]
    with composed_node_options(args('arm_plant')):
        plant = ElPlant()
    with composed_node_options(args('arm_controller')):
        ctrl = CnricController()
    return plant, ctrl


def numpy_friction(fr):
    """The friction law as models/friction.py computed it before its scalar rewrite (the baseline)."""
    def torque(v):
        sgn = np.tanh(v / fr.v_eps)
        e = np.exp(-(v / fr.vs) ** 2)
        return fr.fc * sgn * (1.0 - e) + fr.fs * sgn * e + fr.fv * v
    return torque


def run(mode, ticks, params_path, baseline=False):
    """One closed loop of ``ticks``; baseline: the plant with the cuts undone (the numpy friction law, and sin()
    evaluated in every RK4 stage as before), for the before/after profile in the same process."""
    plant, ctrl = build(mode, params_path)
    if baseline:
        plant.friction.torque = numpy_friction(plant.friction)
        plant.dist_on = True
    plant.activate()
    plant.timer.cancel()                 # we call the step parts ourselves
    ctrl.active = True
    period_ns = int(plant.p['step_period'] * 1e9)
    now = plant.last_ns
    parts = {k: [] for k in ('plant.advance_to', 'plant.publish_state', 'serialize(js)', 'deserialize(js)',
                             'controller.tick', 'loop.step', 'qp.solve')}
    loop_step = ctrl.loop.step
    step_times = []

    def timed_step(*a, **kw):
        t = time.perf_counter()
        out = loop_step(*a, **kw)
        step_times.append(time.perf_counter() - t)
        return out
    ctrl.loop.step = timed_step
    plant.braked = False
    gc.collect()
    gc.freeze()
    for k in range(ticks):
        now += period_ns
        t0 = time.perf_counter()
        plant.advance_to(now)
        t1 = time.perf_counter()
        plant.sim_ns = now
        plant.publish_state(now)
        t2 = time.perf_counter()
        data = serialize_message(plant.js)
        t3 = time.perf_counter()
        msg = deserialize_message(data, JointState)
        t4 = time.perf_counter()
        ctrl.latest, ctrl.latest_arrival_ns = msg, ctrl.now_ns()
        ctrl.tick()
        t5 = time.perf_counter()
        plant.latched_tau = np.clip(np.asarray(ctrl.cmd_msg.effort), -plant.torque_limit, plant.torque_limit)
        if k >= ticks // 10:             # after the warm-up
            for name, dt in (('plant.advance_to', t1 - t0), ('plant.publish_state', t2 - t1),
                             ('serialize(js)', t3 - t2), ('deserialize(js)', t4 - t3), ('controller.tick', t5 - t4)):
                parts[name].append(dt)
            parts['loop.step'].append(step_times[-1])
            parts['qp.solve'].append(ctrl.ctl.qp is not None and ctrl.batch[ctrl.rows - 1 if ctrl.rows else -1,
                                                                              ctrl.col['solve_time']] or 0.0)
    gc.unfreeze()
    out = {name: pct(v) for name, v in parts.items() if v}
    out['qp_variables'] = None if ctrl.ctl.qp is None else int(ctrl.ctl.nx)
    out['tracking_error_max_rad'] = float(np.nanmax(np.abs(ctrl.batch[:ctrl.rows or 1, ctrl.vec['e_nr']])))
    plant.destroy_node()
    ctrl.destroy_node()
    return out


def friction_before_after(n=20000):
    from dob_control_ros.models.friction import StribeckFriction
    fr = StribeckFriction([0.4, 0.4, 0.3, 0.1, 0.1, 0.1], [0.4, 0.4, 0.3, 0.1, 0.1, 0.1],
                          [0.5, 0.5, 0.3, 0.1, 0.1, 0.1], [0.05], 0.01)
    qd = np.array([0.1, -0.2, 0.3, 0.01, -0.05, 0.002])

    def before(v):   # the numpy form of models/friction.py before the scalar path (baseline)
        sgn = np.tanh(v / fr.v_eps)
        e = np.exp(-(v / fr.vs) ** 2)
        return fr.fc * sgn * (1.0 - e) + fr.fs * sgn * e + fr.fv * v
    res = {}
    for name, f in (('before (numpy)', before), ('after (scalar)', fr.torque)):
        t = time.perf_counter()
        for _ in range(n):
            f(qd)
        res[name] = 1e6 * (time.perf_counter() - t) / n
    res['ratio_before_over_after'] = res['before (numpy)'] / res['after (scalar)']
    return res


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--ticks', type=int, default=8000)
    ap.add_argument('--mode', default='both', choices=('enr_bounds', 'torque_limit', 'both'))
    ap.add_argument('--rounds', type=int, default=4, help='before/after blocks, alternated')
    a = ap.parse_args()
    params = load_scenario('arm_free_cnric')
    fd, path = tempfile.mkstemp(suffix='.yaml')
    with os.fdopen(fd, 'w') as f:
        yaml.safe_dump(params, f, sort_keys=False)
    rclpy.init()
    result = {'friction_us': friction_before_after()}
    try:
        for mode in (('enr_bounds', 'torque_limit') if a.mode == 'both' else (a.mode,)):
            # before and after alternate in blocks, so that a change of this VM's speed hits both alike
            blocks = {'before': [], 'after': []}
            for _ in range(a.rounds):
                for label in ('before', 'after'):
                    blocks[label].append(run(mode, a.ticks // a.rounds, path, baseline=label == 'before'))
            result[mode] = blocks['after'][-1]
            result[mode + '_plant_step_before_after'] = {
                label: float(np.median([b['plant.advance_to']['p50_us'] for b in v])) for label, v in blocks.items()}
    finally:
        rclpy.try_shutdown()
        os.unlink(path)
    print(f"friction law per call: before {result['friction_us']['before (numpy)']:.1f} us, after "
          f"{result['friction_us']['after (scalar)']:.1f} us ({result['friction_us']['ratio_before_over_after']:.2f}x)")
    for mode in ('enr_bounds', 'torque_limit'):
        if mode not in result:
            continue
        r = result[mode]
        print(f"\n{mode} (QP {r['qp_variables']} variables), {a.ticks} ticks, after {a.ticks // 10} warm-up:")
        print(f"  {'part':<22}{'p50 [us]':>10}{'p99 [us]':>10}{'max [us]':>10}")
        for name in ('plant.advance_to', 'plant.publish_state', 'serialize(js)', 'deserialize(js)', 'controller.tick',
                     'loop.step', 'qp.solve'):
            v = r.get(name)
            if v:
                print(f"  {name:<22}{v['p50_us']:>10.1f}{v['p99_us']:>10.1f}{v['max_us']:>10.1f}")
        ba = result[mode + '_plant_step_before_after']
        print(f"  plant.advance_to p50 before the cuts {ba['before']:.1f} us, after {ba['after']:.1f} us "
              f"({ba['before'] / ba['after']:.2f}x; blocks alternated in this process)")
        total = sum(r[k]['p50_us'] for k in ('plant.advance_to', 'plant.publish_state', 'deserialize(js)',
                                             'controller.tick'))
        print(f"  one tick of both nodes (p50 sum, without DDS transport): {total:.0f} us of the 500 us period")
    print(json.dumps(result, default=lambda o: None if isinstance(o, float) and not math.isfinite(o) else o))


if __name__ == '__main__':
    main()
