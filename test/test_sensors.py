"""The sensor and actuator models (models/sensors.py): their statistics against their definitions."""
import math

import numpy as np
import pytest

from dob_control_ros.models.sensors import SampledSensor, SensorSpec, TorqueDac

H = 0.001


def _run(spec, q_of_t, qd_of_t, n_samples=20000, n=1):
    s = SampledSensor(spec, n, H)
    t = np.arange(n_samples) * H
    out = [s.measure(np.full(n, q_of_t(tk)), np.full(n, qd_of_t(tk))) for tk in t]
    return t, np.array([o[0] for o in out]), np.array([o[1] for o in out])


def test_ideal_sensor_returns_the_truth():
    s = SampledSensor(SensorSpec(), 2, H)
    q, qd = s.measure([0.1, -0.2], [1.0, 2.0])
    assert s.ideal and q.tolist() == [0.1, -0.2] and qd.tolist() == [1.0, 2.0]


def test_quantisation_lies_on_the_count_grid_with_uniform_error():
    counts = 4096.0
    step = 2 * math.pi / counts
    t, q, _ = _run(SensorSpec(counts_per_rev=(counts,)), lambda t: 0.4 * math.sin(3.1 * t) + 0.123,
                   lambda t: 0.0)
    true = 0.4 * np.sin(3.1 * t) + 0.123
    err = q[:, 0] - true
    assert np.allclose(q[:, 0] / step, np.round(q[:, 0] / step), atol=1e-9)     # on the grid
    assert np.max(np.abs(err)) <= step / 2 + 1e-12
    assert abs(np.var(err) / (step ** 2 / 12) - 1.0) < 0.05                      # uniform: step^2 / 12
    assert abs(np.mean(err)) < 0.02 * step                                       # mid-tread: no bias


def test_noise_has_the_stated_variance_and_the_seed_repeats_it():
    spec = SensorSpec(noise_std=(1e-3,), seed=7)
    t, q, _ = _run(spec, lambda t: 0.5, lambda t: 0.0)
    err = q[:, 0] - 0.5
    assert abs(np.std(err) / 1e-3 - 1.0) < 0.03                                 # 20000 samples: ~0.5 % std error
    assert abs(np.corrcoef(err[:-1], err[1:])[0, 1]) < 0.03                      # white
    _, q2, _ = _run(spec, lambda t: 0.5, lambda t: 0.0)
    assert np.array_equal(q, q2)


def test_delay_shifts_by_whole_samples():
    t, q, qd = _run(SensorSpec(delay_samples=3), lambda t: t, lambda t: 1.0 + t, n_samples=50)
    assert np.allclose(q[3:, 0], t[:-3]) and np.allclose(q[:3, 0], 0.0)          # the first sample held
    assert np.allclose(qd[3:, 0], 1.0 + t[:-3])


def test_differentiated_velocity_follows_the_slope_and_filters_at_its_cutoff():
    fc = 20.0
    spec = SensorSpec(velocity='differentiated', velocity_cutoff_hz=fc)
    # a ramp: after the filter's transient (time constant 1 / (2 pi fc) = 8 ms) the slope exactly
    t, _, v = _run(spec, lambda t: 0.3 * t, lambda t: 0.0, n_samples=500)
    assert v[0, 0] == 0.0 and abs(v[-1, 0] - 0.3) < 1e-9
    # a sinusoid at the cut-off: amplitude 1/sqrt(2) of the true velocity's (first order; the backward difference
    # and the discretisation move it by < 1 % at f h = 0.02)
    w = 2 * math.pi * fc
    t, _, v = _run(spec, lambda t: math.sin(w * t), lambda t: 0.0, n_samples=4000)
    amp = np.max(np.abs(v[2000:, 0])) / w
    assert abs(amp - 1 / math.sqrt(2)) < 0.02


def test_differentiated_velocity_of_quantised_position_is_a_multiple_of_step_over_h_without_filter():
    step = 2 * math.pi / 1000.0
    _, _, v = _run(SensorSpec(counts_per_rev=(1000.0,), velocity='differentiated'), lambda t: 0.2 * t,
                   lambda t: 0.0, n_samples=3000)
    k = v[:, 0] * H / step
    assert np.allclose(k, np.round(k), atol=1e-6) and set(np.round(k).astype(int)) <= {0, 1}
    assert abs(np.mean(v[1:, 0]) - 0.2) < 0.01                                   # right on average


@pytest.mark.parametrize('bad', [dict(velocity='estimated'), dict(delay_samples=-1), dict(delay_samples=1.5),
                                 dict(noise_std=(-1.0,)), dict(counts_per_rev=(math.nan,)),
                                 dict(velocity_cutoff_hz=-1.0), dict(noise_std=(1.0, 2.0, 3.0)),
                                 dict(velocity='differentiated', velocity_noise_std=(0.1,))])
def test_bad_specs_are_refused(bad):
    with pytest.raises(ValueError):
        SampledSensor(SensorSpec(**bad), 2, H)


def test_dac_clips_and_quantises_to_signed_levels():
    dac = TorqueDac([1.0, 0.5], bits=12, n=2)
    step = np.array([1.0, 0.5]) / 2048
    tau = np.array([0.123456, -0.2])
    out = dac.apply(tau)
    assert np.all(np.abs(out - tau) <= step / 2 + 1e-15)
    assert np.allclose(out / step, np.round(out / step))
    assert dac.apply([0.0, 0.0]).tolist() == [0.0, 0.0]                          # zero is a level
    assert np.allclose(dac.apply([5.0, -5.0]), [1.0 - step[0], -0.5])            # full scale: 2^11 - 1 up, 2^11 down
    assert np.allclose(TorqueDac([1.0], bits=0).apply([3.0]), [1.0])             # no DAC: only the clip
    assert TorqueDac([math.inf], bits=0, n=2).apply([3.0, -1e9]).tolist() == [3.0, -1e9]   # no limit (the default)
    for bad in (dict(max_torque=[math.inf], bits=12), dict(max_torque=[0.0]), dict(max_torque=[math.nan]),
                dict(max_torque=[1.0, 2.0, 3.0], n=2), dict(max_torque=[1.0], bits=40)):
        with pytest.raises(ValueError):
            TorqueDac(**bad)


def _flexible_arm_samples(overrides, n=40):
    """n samples of the flexible arm's plant loop (its step response to a held torque) with its PLANT_PARAMS."""
    from dob_control_ros.systems.flexible_arm.schema import PLANT_PARAMS, make_plant_loop
    pp = {q.name: q.default for q in PLANT_PARAMS}
    pp.update(overrides)
    loop = make_plant_loop(pp)
    ys, ss = [], []
    for _ in range(n):
        s = loop.sample()
        ys.append(s.y)
        ss.append(s.x[[2, 6]])
        loop.advance([2.0, -1.0])
    return loop, np.array(ys), np.array(ss)


def test_the_flexible_arm_measures_through_the_shared_sensor_model():
    """The flexible arm's plant (seed 004) uses models/sensors.py like every other plant: its white noise is the
    draw it always was (the seed's SNR, from noise.seed: sigma * standard normals, bit for bit, so recorded runs
    keep their noise), and an encoder's counts and a delay are there by parameter."""
    loop, y, s = _flexible_arm_samples({'noise.snr_db': 60.0})
    sigma = (np.pi / 3) / 10 ** 3
    assert loop.sigma == sigma
    rng = np.random.default_rng(4)
    np.testing.assert_array_equal(y, s + sigma * rng.standard_normal((len(y), 2)))
    # an encoder of 4096 counts/rev: the angles on its grid, within half a count of the truth
    _, y, s = _flexible_arm_samples({'sensor.counts_per_rev': [4096.0, 4096.0]})
    step = 2 * np.pi / 4096
    np.testing.assert_allclose(y / step, np.round(y / step), atol=1e-9)
    assert np.abs(y - s).max() <= step / 2 + 1e-15 and np.abs(y - s).max() > step / 10
    # a delay of 3 periods: the angle of 3 samples before (the first held)
    _, y, s = _flexible_arm_samples({'sensor.delay_samples': 3})
    np.testing.assert_array_equal(y[3:], s[:-3])
    np.testing.assert_array_equal(y[:3], np.repeat(s[:1], 3, axis=0))


@pytest.mark.parametrize('stds', [(0.01, 0.01, 0.017), (0.0, 0.02, 0.0), (0.01, 0.0, 0.017), (0.0, 0.0, 0.017)])
def test_the_multirotor_odometry_is_the_draw_its_plant_made(stds):
    """models/sensors.PoseSensor is the multirotor plant's odometry noise moved into the shared model: from the same
    seed it gives the plant's old draws bit for bit (written out here as the plant had them: position, body velocity,
    attitude, each only when its std is > 0), so the _hw scenarios fly the same noise; a position quantum puts the
    position on its grid."""
    from dob_control_ros.models.multirotor import quat_mul
    from dob_control_ros.models.sensors import PoseSensor
    sp, sv, sa = stds
    sensor = PoseSensor(sp, sv, sa, seed=2, h=0.01)
    rng = np.random.default_rng(2)
    truth = np.random.default_rng(9)
    for _ in range(50):
        p, v = truth.normal(size=3), truth.normal(size=3)
        q = truth.normal(size=4)
        q /= np.linalg.norm(q)
        pm, qm, vm = sensor.measure(p, q, v)
        p_old, v_old, q_old = p.copy(), v.copy(), q.copy()
        if sp > 0:
            p_old += rng.normal(0.0, sp, 3)
        if sv > 0:
            v_old += rng.normal(0.0, sv, 3)
        if sa > 0:
            e = rng.normal(0.0, sa, 3)
            q_old = quat_mul(q_old, np.array([1.0, 0.5 * e[0], 0.5 * e[1], 0.5 * e[2]]))
            q_old /= np.linalg.norm(q_old)
        np.testing.assert_array_equal(pm, p_old)
        np.testing.assert_array_equal(vm, v_old)
        np.testing.assert_array_equal(qm, q_old)
    grid = PoseSensor(position_quantum=0.005)
    pm, _, _ = grid.measure(np.array([0.0123, -0.0071, 1.0]), np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(3))
    np.testing.assert_allclose(pm, [0.01, -0.005, 1.0], atol=1e-15)
    with pytest.raises(ValueError, match='attitude_noise_std'):
        PoseSensor(attitude_noise_std=-1.0)
