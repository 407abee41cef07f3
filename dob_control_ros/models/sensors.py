"""Sensor and actuator models of a sampled robot (issue 15): what a controller on real hardware sees instead of the
simulated state, and what its torque command becomes on the way to the motor.

Per sample k of period h (the plant's step), of a position vector q (joint angles, or a pose):

    delayed:    q_d[k] = q[k - delay_samples]                  (a measurement delay of whole samples)
    noisy:      q_n[k] = q_d[k] + w[k],  w ~ N(0, noise_std^2) (white, from a seeded generator)
    quantised:  q_m[k] = step * round(q_n[k] / step)            (mid-tread: an encoder read as counts,
                                                                 step = 2 pi / counts_per_rev; error in
                                                                 [-step/2, step/2], variance step^2 / 12)
    velocity:   'true'           v_m[k] = q'[k - delay_samples] + w_v[k]
                'differentiated' v_m[k] = low-pass of (q_m[k] - q_m[k-1]) / h, first order, cut-off f_c:
                                 v_m[k] = v_m[k-1] + a (raw - v_m[k-1]),  a = 1 - exp(-2 pi f_c h)
                                 (f_c = 0: the raw backward difference)

The noise goes in before the quantiser, as on an analog channel sampled by an ADC; an encoder has no additive
noise (noise_std 0) and its only error is the count. The order is what a reader of a bag can check: the
difference between measured and true positions lies on the step grid only without noise.

TorqueDac: the command as the motor amplifier receives it: clipped to +-max_torque, then quantised by a signed
(two's complement) DAC of the given bits whose full scale is max_torque: step = max_torque / 2^(bits-1), levels
k step for k in [-2^(bits-1), 2^(bits-1) - 1] (zero torque is a level; bits 0: no quantisation).

Every generator is seeded: the same seed and the same true trajectory give the same measurements, so a lockstep
run stays deterministic.
"""
import math
from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

VELOCITY_SOURCES = ('true', 'differentiated')


@dataclass(frozen=True)
class SensorSpec:
    """One channel group's sensor, per element (a scalar applies to every element).

    counts_per_rev: encoder counts per revolution of the measured coordinate (0: not quantised); or
    quantum: the step in the coordinate's own unit (m for a pose; overrides counts_per_rev when > 0).
    noise_std: white noise on the position [unit]; velocity_noise_std: on a 'true' velocity [unit/s].
    delay_samples: whole samples between the true state and its measurement.
    velocity: 'true' or 'differentiated'; velocity_cutoff_hz: the differentiator's low-pass (0: none)."""
    counts_per_rev: Sequence[float] = (0.0,)
    quantum: Sequence[float] = (0.0,)
    noise_std: Sequence[float] = (0.0,)
    velocity_noise_std: Sequence[float] = (0.0,)
    delay_samples: int = 0
    velocity: str = 'true'
    velocity_cutoff_hz: float = 0.0
    seed: int = 0

    @property
    def ideal(self) -> bool:
        return (not any(self.counts_per_rev) and not any(self.quantum) and not any(self.noise_std)
                and not any(self.velocity_noise_std) and self.delay_samples == 0 and self.velocity == 'true')


def _per_element(values, n, name, low=0.0, allow_inf=False):
    v = np.atleast_1d(np.asarray(values, dtype=float))
    if v.size == 1:
        v = np.full(n, float(v[0]))
    if v.size != n:
        raise ValueError(f'{name}: {v.size} values for {n} channels (give 1 or {n})')
    if np.any(np.isnan(v)) or (not allow_inf and not np.all(np.isfinite(v))) or np.any(v < low):
        raise ValueError(f"{name}: every value must be {'' if allow_inf else 'finite and '}>= {low:g}, "
                         f'got {v.tolist()}')
    return v


def lowpass_coefficient(cutoff_hz, h):
    """a of the first-order low-pass v += a (raw - v) sampled every h (cut-off 0: no filter, a = 1)."""
    return 1.0 - math.exp(-2.0 * math.pi * cutoff_hz * h) if cutoff_hz > 0.0 else 1.0


class SampledSensor:
    """The measurement of n positions (and their velocities) sampled every h seconds; see the module doc."""

    def __init__(self, spec: SensorSpec, n: int, h: float):
        if spec.velocity not in VELOCITY_SOURCES:
            raise ValueError(f"velocity: {spec.velocity!r}; choose from {', '.join(VELOCITY_SOURCES)}")
        if not (isinstance(spec.delay_samples, int) and 0 <= spec.delay_samples <= 10000):
            raise ValueError(f'delay_samples: a whole number of samples in [0, 10000], got {spec.delay_samples!r}')
        if not (math.isfinite(spec.velocity_cutoff_hz) and spec.velocity_cutoff_hz >= 0.0):
            raise ValueError(f'velocity_cutoff_hz must be finite and >= 0, got {spec.velocity_cutoff_hz}')
        if not h > 0.0:
            raise ValueError(f'sample period must be > 0, got {h}')
        self.spec, self.n, self.h = spec, n, float(h)
        counts = _per_element(spec.counts_per_rev, n, 'counts_per_rev')
        quantum = _per_element(spec.quantum, n, 'quantum')
        with np.errstate(divide='ignore'):
            from_counts = np.where(counts > 0.0, 2.0 * math.pi / np.where(counts > 0.0, counts, 1.0), 0.0)
        self.step = np.where(quantum > 0.0, quantum, from_counts)
        self.noise_std = _per_element(spec.noise_std, n, 'noise_std')
        self.velocity_noise_std = _per_element(spec.velocity_noise_std, n, 'velocity_noise_std')
        if spec.velocity == 'differentiated' and np.any(self.velocity_noise_std > 0.0):
            raise ValueError('velocity_noise_std applies to a true velocity; a differentiated one has the '
                             "position's noise and quantisation (set it to 0)")
        self.ideal = spec.ideal
        self.quantised = bool(np.any(self.step > 0.0))
        self.rng = np.random.default_rng(spec.seed)
        self.alpha = lowpass_coefficient(spec.velocity_cutoff_hz, self.h)
        self.history = []            # the last delay_samples + 1 true (q, qd), newest last
        self.last_q = None           # the previous measured position (differentiator)
        self.v_filtered = None

    def quantise(self, q):
        if not self.quantised:
            return q
        safe = np.where(self.step > 0.0, self.step, 1.0)
        return np.where(self.step > 0.0, np.round(q / safe) * safe, q)

    def measure(self, q, qd, dt: Optional[float] = None):
        """The measurement at this sample of the true (q, qd); dt: the time since the previous sample (None = h).
        Call once per sample: each call draws new noise and moves the delay line."""
        q = np.asarray(q, dtype=float)
        qd = np.asarray(qd, dtype=float)
        if self.ideal:
            return q.copy(), qd.copy()
        self.history.append((q.copy(), qd.copy()))
        if len(self.history) > self.spec.delay_samples + 1:
            self.history.pop(0)
        q_true, qd_true = self.history[0]         # before delay_samples samples exist: the first one held
        q_m = q_true
        if np.any(self.noise_std > 0.0):
            q_m = q_m + self.noise_std * self.rng.standard_normal(self.n)
        q_m = self.quantise(q_m)
        if self.spec.velocity == 'true':
            v_m = qd_true
            if np.any(self.velocity_noise_std > 0.0):
                v_m = v_m + self.velocity_noise_std * self.rng.standard_normal(self.n)
        else:
            h = self.h if dt is None or not dt > 0.0 else float(dt)
            if self.last_q is None:
                raw = np.zeros(self.n)           # a differentiator has no velocity before its second sample
                self.v_filtered = raw
            else:
                raw = (q_m - self.last_q) / h
                a = self.alpha if dt is None else lowpass_coefficient(self.spec.velocity_cutoff_hz, h)
                self.v_filtered = self.v_filtered + a * (raw - self.v_filtered)
            v_m = self.v_filtered
            self.last_q = q_m
        return q_m, np.array(v_m, dtype=float)


class PoseSensor:
    """A rigid body's odometry (the multirotor's): position [m] and body velocity [m/s] through a SampledSensor (white
    noise; a position quantum, a pose read on a grid), then the attitude through a small random rotation,
    q_m = q (x) [1, e/2] normalised (the first-order quaternion of the rotation vector e), e ~ N(0, attitude_std^2)
    per axis. One seeded generator draws position, velocity, then attitude noise, each only when its std is > 0: the
    multirotor plant's draws before it moved here, so a seed gives the same odometry as it did. No delay here: the
    plant publishes late instead, stamped when measured (odometry.delay_steps), which is a transport delay."""

    def __init__(self, position_noise_std=0.0, velocity_noise_std=0.0, attitude_noise_std=0.0, seed=0,
                 position_quantum=0.0, h=1.0):
        self.translational = SampledSensor(SensorSpec(quantum=(position_quantum,), noise_std=(position_noise_std,),
                                                      velocity_noise_std=(velocity_noise_std,), seed=seed), 3, h)
        if not (math.isfinite(attitude_noise_std) and attitude_noise_std >= 0.0):
            raise ValueError(f'attitude_noise_std must be finite and >= 0, got {attitude_noise_std}')
        self.attitude_noise_std = float(attitude_noise_std)

    def measure(self, p, q, v_body):
        """(p, q [w, x, y, z], v_body) as measured at this sample (call once per sample: it draws the noise)."""
        p_m, v_m = self.translational.measure(p, v_body)
        q = np.asarray(q, dtype=float)
        if self.attitude_noise_std > 0.0:
            from dob_control_ros.models.multirotor import quat_mul
            e = self.attitude_noise_std * self.translational.rng.standard_normal(3)
            q = quat_mul(q, np.array([1.0, 0.5 * e[0], 0.5 * e[1], 0.5 * e[2]]))
            q /= np.linalg.norm(q)
        return p_m, q.copy(), v_m


class TorqueDac:
    """A torque command through a signed DAC: clipped to +-max_torque, quantised to step = max_torque / 2^(bits-1)."""

    def __init__(self, max_torque, bits: int = 0, n: int = 1):
        v = _per_element(max_torque, n, 'max_torque', allow_inf=True)      # inf: no limit (without a DAC)
        if not np.all(v > 0.0):
            raise ValueError(f'max_torque must be > 0 (inf: none), got {v.tolist()}')
        self.max_torque = v
        if not (isinstance(bits, int) and 0 <= bits <= 32):
            raise ValueError(f'dac bits: a whole number in [0, 32], got {bits!r}')
        self.bits = bits
        finite = np.isfinite(self.max_torque)
        if bits and not np.all(finite):
            raise ValueError('a DAC needs a finite max_torque per joint (its full scale)')
        self.step = self.max_torque / 2 ** (bits - 1) if bits else np.zeros(n)
        self.levels = (-(2 ** (bits - 1)), 2 ** (bits - 1) - 1) if bits else None

    def apply(self, tau):
        tau = np.clip(np.asarray(tau, dtype=float), -self.max_torque, self.max_torque)
        if not self.bits:
            return tau
        return np.clip(np.round(tau / self.step), *self.levels) * self.step
