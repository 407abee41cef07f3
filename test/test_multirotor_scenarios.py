"""End to end, seed 002: the runner starts the quadrotor plant, the multirotor_observer node, the linear MPC
controller and the recorder as real processes over DDS, records, and checks the bag offline. Two short runs in
`make test` (10 s of wall clock each instead of the suite's 15 s: the steady window is the last 3 s, the start-up
takes ~3 s), the observer embedded and as its own node; the suite runs the no-observer hover beside them (README).

Hover under 0.3/0.2 N of wind and a 20 % mass error with the observer as its own node: the steady offset is below
5 cm (measured 3e-8 .. 1.6e-2 m on the wall clock, the worst with the controller starved of CPU: see the scenario
file; 0.473 m without the observer; the issue's 1 cm is the embedded observer's check, the other run here), the
observer re-run on the bag gives its recorded estimates (2e-16), and the estimate holds the payload's weight
shortfall along z."""
import pytest

from scenario_helpers import assert_passed, run_all

DURATION_S = 10.0


@pytest.fixture(scope='module')
def runs(tmp_path_factory):
    return run_all(('multirotor_hover_wind_mass', 'multirotor_hover_wind_mass_observer_node'),
                   tmp_path_factory.mktemp('multirotor'), plots=('multirotor_hover_wind_mass_observer_node',),
                   duration=DURATION_S)


def test_hover_with_the_embedded_observer_is_within_the_issues_centimetre(runs):
    """The default mode (observer inside the controller): its scenario file's checks, the issue's 1 cm among them
    (measured 7e-7 .. 5.7e-6 m at 84-96 Hz control, 3 runs; 0.473 m without an observer)."""
    rep = runs['multirotor_hover_wind_mass']
    assert_passed('multirotor_hover_wind_mass', rep)
    assert rep['metrics']['steady_offset_m'] < 0.01 and rep['metrics']['observer'] == 'embedded'


def test_hover_with_the_observer_node_is_offset_free(runs):
    rep = runs['multirotor_hover_wind_mass_observer_node']
    assert_passed('multirotor_hover_wind_mass_observer_node', rep)
    m = rep['metrics']
    assert m['steady_offset_m'] < 0.05 and m['observer_replay_compared'] > 0.8 * DURATION_S / 0.01 * 0.5
    # d_z holds the payload: thrust sized for 0.68 kg lifts 0.816 kg, d = -(0.2 g) in the model's terms (the MPC's
    # thrust deviation T = 0.2 g balances it): measured -1.9611 .. -1.9626 m/s^2 (5 runs) and -2.0027 in the
    # CPU-starved run of the scenario file's note (+2.1 %); limit 6 %, 3x that (0 without an observer)
    assert m['d_hat_final_z'] == pytest.approx(-0.2 * 9.8066, rel=0.06)
    assert m['mass_true'] == pytest.approx(0.816)


def test_replay_reruns_the_observer_node_and_refuses_the_controllers_missing_observer(runs):
    """python -m dob_control_ros.replay --node multirotor_observer: the observer node re-run through its loop
    object with the commands it integrated (/quad/observer/status): 2.2e-16 m/s^2 (the N <-> m/s^2 round trip of
    the recorded force); the controller, which had no observer of its own in this run, is refused."""
    from dob_control_ros.replay import ReplayUnavailable, replay
    run_dir = runs['multirotor_hover_wind_mass_observer_node']['run_dir']
    rep = replay(run_dir, 'multirotor_observer')
    assert rep['max_abs_diff'] <= 1e-12 and rep['compared'] > 0.5 * DURATION_S / 0.01
    with pytest.raises(ReplayUnavailable, match='observer.mode node'):
        replay(run_dir, 'mpc_controller')
