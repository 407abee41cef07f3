"""Multirotor position MPC (seed 002): offset-free linear MPC with the augmented-state disturbance observer,
against a nonlinear quadrotor plant with its own attitude loop.

    interface.py         topics and message types (the RollPitchYawrateThrust mapping onto JointState)
    schema.py            parameter schemas of the plant and the controller (the observer node shares it)
    loops.py             the step contract: ObserverLoop, MpcLoop (safety chain, command mapping), Reference
    mpc_controller.py    the controller node;  observer_node.py  the observer as its own node
    checks.py, plots.py  evaluation of a run (metrics, the observer re-run, the suite table)
Algorithms: models/multirotor.py, observers/multirotor_dob.py, controllers/multirotor_lmpc.py. Plant:
sim_nodes/multirotor_plant.py. Scenarios: config/multirotor_*.yaml."""
from dob_control_ros.systems import ScenarioKind, System

_HERE = 'dob_control_ros.systems.multirotor'

SYSTEM = System(
    name='multirotor',
    seed='002',
    description='quadrotor position control: offset-free linear MPC with a disturbance observer',
    kinds=(ScenarioKind(name='multirotor', compute=f'{_HERE}.checks:compute', metrics=f'{_HERE}.checks:METRICS',
                        plots=f'{_HERE}.plots:make_plots',
                        summary=(('steady offset [m]', 'steady_offset_m', 1.0), ('tracking RMS [m]', 'tracking_rms_m', 1.0),
                                 ('solve p50 [ms]', 'solve_time_p50_s', 1e3), ('solve p99 [ms]', 'solve_time_p99_s', 1e3),
                                 ('fallbacks', 'fallback_fraction', 1.0)),
                        record_topics=f'{_HERE}.interface:TOPICS',
                        settings=('controller', 'plant', 'window_start_s', 'steady_window_s')),),
    nodes={'multirotor_plant': 'sim_nodes.multirotor_plant', 'mpc_controller': f'{_HERE}.mpc_controller',
           'multirotor_observer': f'{_HERE}.observer_node'},
    parameters={'multirotor_plant': f'{_HERE}.schema:PLANT_PARAMS', 'mpc_controller': f'{_HERE}.schema:MPC_PARAMS',
                'multirotor_observer': f'{_HERE}.schema:MPC_PARAMS'},
    console_scripts={'multirotor_plant': 'sim_nodes.multirotor_plant:main',
                     'multirotor_mpc_controller': f'{_HERE}.mpc_controller:main',
                     'multirotor_observer': f'{_HERE}.observer_node:main'},
    suite_tables=f'{_HERE}.checks:suite_tables',
    replays={'mpc_controller': f'{_HERE}.checks:replay_mpc_controller',
             'multirotor_observer': f'{_HERE}.checks:replay_multirotor_observer'},
)
