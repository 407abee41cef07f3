"""6-DOF arm, C-NRIC (seed 001): nominal robot + CTC + robust input tau_a, a ProxSuite QP on the nominal
acceleration (e_nr bounds; torque limiting with lambda), 2 kHz loop. Runs on the Euler-Lagrange plant
(systems/euler_lagrange: interface, model and per-joint parameters).

    schema.py            the controller's parameter schema, the ConstrainedNric it builds, a tick's timing
    cnric_controller.py  the controller node
    checks.py, plots.py  evaluation of a run (metrics, offline re-run of the controller, the suite table)
Plant: sim_nodes/el_plant.py (a URDF arm). Scenarios: config/arm_*.yaml."""
from dob_control_ros.systems import ScenarioKind, System

_HERE = 'dob_control_ros.systems.arm_cnric'

SYSTEM = System(
    name='arm_cnric',
    seed='001',
    description='6-DOF URDF arm, C-NRIC with the e_nr-bound and torque-limit QPs',
    kinds=(ScenarioKind(
        name='arm_cnric', compute=f'{_HERE}.checks:compute_arm', plots=f'{_HERE}.plots:make_arm_plots',
        metrics=f'{_HERE}.checks:METRICS',
        summary=(('peak contact force [N]', 'contact_force_peak_n', 1.0), ('peak |tau_a| [N m]', 'tau_a_peak', 1.0),
                 ('max |e_nr| [rad]', 'e_nr_max_abs', 1.0),
                 ('worst RMS q_r - q_d [rad]', 'tracking_rms_worst_joint', 1.0),
                 ('solve p99 [us]', 'solve_time_p99_s', 1e6), ('control rate [Hz]', 'control_rate_hz', 1.0),
                 ('on time', 'control_on_time_fraction', 1.0)),
        settings=('robot', 'controller', 'window_start_s')),),
    nodes={'arm_plant': 'sim_nodes.el_plant', 'arm_controller': f'{_HERE}.cnric_controller'},
    parameters={'arm_plant': 'dob_control_ros.systems.euler_lagrange.schema:PLANT_PARAMS',
                'arm_controller': f'{_HERE}.schema:CNRIC_PARAMS'},
    console_scripts={'cnric_controller': f'{_HERE}.cnric_controller:main'},
    suite_tables=f'{_HERE}.checks:arm_table',
    replays={'arm_controller': f'{_HERE}.checks:replay_arm_controller'},
)
