"""Flexible two-link manipulator (seed 004): terminal-set MPC and offset-free output-feedback MPC with target
selection, against the continuous linear model of the seed's mass-spring abstraction, in lockstep.

    interface.py          topics and message types
    schema.py             parameter schemas of the plant and the controller (the observer node shares it)
    loops.py              the step contract: ObserverLoop, ControllerLoop (safety chain)
    controller_node.py    the controller node;  observer_node.py  the observer as its own node
    checks.py, plots.py   evaluation of a run (step response, eq. 25 from the bag, re-runs, suite table)
Algorithms: models/flexible_arm.py, observers/offset_free.py, controllers/flexible_arm_mpc.py. Plant:
sim_nodes/flexible_arm_plant.py. Scenarios: config/flexarm_*.yaml."""
from dob_control_ros.systems import ScenarioKind, System

_HERE = 'dob_control_ros.systems.flexible_arm'

SYSTEM = System(
    name='flexible_arm',
    seed='004',
    description='flexible two-link manipulator: terminal-set MPC, offset-free output-feedback MPC',
    kinds=(ScenarioKind(name='flexible_arm', compute=f'{_HERE}.checks:compute', metrics=f'{_HERE}.checks:METRICS',
                        plots=f'{_HERE}.plots:make_plots',
                        summary=(('settling [steps]', 'settling_steps', 1.0), ('overshoot [%]', 'overshoot_pct', 1.0),
                                 ('steady offset [rad]', 'steady_offset_rad', 1.0),
                                 ('solve p99 [ms]', 'solve_time_p99_s', 1e3), ('fallbacks', 'fallback_fraction', 1.0)),
                        record_topics=f'{_HERE}.interface:TOPICS',
                        settings=('controller', 'plant', 'settle_band', 'steady_window_s', 'window_start_s',
                                  'd_band')),),
    nodes={'flexible_arm_plant': 'sim_nodes.flexible_arm_plant',
           'flexible_arm_controller': f'{_HERE}.controller_node',
           'flexible_arm_observer': f'{_HERE}.observer_node'},
    parameters={'flexible_arm_plant': f'{_HERE}.schema:PLANT_PARAMS',
                'flexible_arm_controller': f'{_HERE}.schema:CONTROLLER_PARAMS',
                'flexible_arm_observer': f'{_HERE}.schema:CONTROLLER_PARAMS'},
    console_scripts={'flexible_arm_plant': 'sim_nodes.flexible_arm_plant:main',
                     'flexible_arm_controller': f'{_HERE}.controller_node:main',
                     'flexible_arm_observer': f'{_HERE}.observer_node:main'},
    suite_tables=f'{_HERE}.checks:suite_tables',
    replays={'flexible_arm_controller': f'{_HERE}.checks:replay_controller',
             'flexible_arm_observer': f'{_HERE}.checks:replay_observer'},
)
