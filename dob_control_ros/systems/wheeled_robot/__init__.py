"""Wheeled mobile robot (seed 000): disturbance-rejection MPC of a unicycle head point following a virtual
leader, with the two disturbance observers DOB1 (unknown d) and DOB2 (known harmonic frequencies).

    interface.py         topics, message types, the MPC status keys
    loops.py             the observer's step contract (WmrObserverLoop), shared by the nodes and the re-run
    drmpc_controller.py  the controller node (DRMPC; the observer embedded, or observer.mode: node)
    observer_node.py     the observer as its own node (wmr_observer)
    observer_replay.py   the observer's per-tick contract and its offline re-run
    checks.py, plots.py, suite.py   evaluation of a run
Plants: sim_nodes/wmr_plant.py, sim_nodes/virtual_leader.py. Scenarios: config/wmr_*.yaml."""
from dob_control_ros.systems import ScenarioKind, System

_HERE = 'dob_control_ros.systems.wheeled_robot'

SYSTEM = System(
    name='wheeled_robot',
    seed='000',
    description='unicycle head-point plant, DOB1/DOB2 observers, DRMPC with diamond input set',
    kinds=(ScenarioKind(
        name='wmr',
        compute=f'{_HERE}.checks:compute',
        metrics=f'{_HERE}.checks:METRICS',
        plots=f'{_HERE}.plots:make_wmr_plots',
        summary=(('tracking RMS [m]', 'tracking_rms_m', 1.0), ('d-estimation RMS / amplitude', 'estimation_rms_ratio', 1.0),
                 ('solve p50 [ms]', 'solve_time_p50_s', 1e3), ('solve p99 [ms]', 'solve_time_p99_s', 1e3),
                 ('control rate [Hz]', 'control_rate_hz', 1.0), ('fallbacks', 'fallback_total', 1)),
        record_topics=f'{_HERE}.interface:TOPIC_TYPES', settings=('window_start_fraction', 'window_start_s')),),
    nodes={'virtual_leader': 'sim_nodes.virtual_leader', 'wmr_plant': 'sim_nodes.wmr_plant',
           'drmpc_controller': f'{_HERE}.drmpc_controller', 'wmr_observer': f'{_HERE}.observer_node'},
    parameters={'drmpc_controller': f'{_HERE}.schema:DRMPC_PARAMS', 'wmr_plant': f'{_HERE}.schema:WMR_PLANT_PARAMS',
                'virtual_leader': f'{_HERE}.schema:LEADER_PARAMS', 'wmr_observer': f'{_HERE}.schema:OBSERVER_PARAMS'},
    console_scripts={'wmr_plant': 'sim_nodes.wmr_plant:main', 'virtual_leader': 'sim_nodes.virtual_leader:main',
                     'drmpc_controller': f'{_HERE}.drmpc_controller:main',
                     'wmr_observer': f'{_HERE}.observer_node:main'},
    suite_tables=f'{_HERE}.suite:suite_table',
    replays={'drmpc_controller': f'{_HERE}.replays:replay_drmpc_controller',
             'wmr_observer': f'{_HERE}.replays:replay_wmr_observer'},
)
