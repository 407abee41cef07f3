"""Disturbance signals d_v(t) for the simulated plants (seed 000: harmonic with known
frequencies; an unknown bounded one; band-limited Gaussian noise, the seed's Extension 3).

Every signal is a deterministic function of time (the noise from a seeded generator), so a run
can be reproduced and the plant can publish the exact value it applied.
"""
import math

import numpy as np


class HarmonicDisturbance:
    """sum_i A_i sin(c_i t + phi_i): what the DOB2 exosystem W generates (seed 000, Case 2)."""

    def __init__(self, amplitudes, frequencies, phases):
        self.a = np.asarray(amplitudes, dtype=float)
        self.c = np.asarray(frequencies, dtype=float)
        self.phi = np.asarray(phases, dtype=float)
        if not (self.a.shape == self.c.shape == self.phi.shape):
            raise ValueError('harmonic amplitudes, frequencies and phases must have the same length')

    def __call__(self, t):
        return float(np.sum(self.a * np.sin(self.c * t + self.phi)))

    @property
    def bound(self):
        return float(np.sum(np.abs(self.a)))


class SmoothSquareDisturbance:
    """A bounded, non-harmonic signal with no frequency known to the observers:
    amplitude * tanh(sharpness * sin(2 pi t / period)), a square wave with smooth edges."""

    def __init__(self, amplitude, period, sharpness=4.0):
        if period <= 0.0:
            raise ValueError(f'unknown disturbance period must be > 0, got {period}')
        self.amplitude, self.period, self.sharpness = float(amplitude), float(period), float(sharpness)

    def __call__(self, t):
        return self.amplitude * math.tanh(self.sharpness * math.sin(2.0 * math.pi * t / self.period))

    @property
    def bound(self):
        return abs(self.amplitude)


def butter2_lowpass(wn):
    """(b, a) of the 2nd-order digital Butterworth low-pass at normalised cut-off wn (1 = Nyquist): the bilinear
    transform of s^2 + sqrt(2) s + 1 with the cut-off pre-warped, K = tan(pi wn / 2). What scipy.signal.butter(2,
    wn) gives (test_models_observers.py checks it to 1e-12); written here so that the plants need not import
    scipy.signal (1.4 s of the WMR plant's 1.7 s start-up)."""
    k = math.tan(0.5 * math.pi * wn)
    norm = 1.0 / (1.0 + math.sqrt(2.0) * k + k * k)
    b0 = k * k * norm
    return (np.array([b0, 2.0 * b0, b0]),
            np.array([1.0, 2.0 * (k * k - 1.0) * norm, (1.0 - math.sqrt(2.0) * k + k * k) * norm]))


def lfilter2(b, a, x, zi):
    """A 2nd-order IIR filter over x from the state zi (direct form II transposed, as scipy.signal.lfilter with
    a[0] = 1): (y, final state)."""
    b0, b1, b2 = (float(v) for v in b)
    a1, a2 = float(a[1]), float(a[2])
    z0, z1 = float(zi[0]), float(zi[1])
    y = np.empty(len(x))
    for i, xi in enumerate(np.asarray(x, dtype=float).tolist()):
        yi = b0 * xi + z0
        z0 = b1 * xi - a1 * yi + z1
        z1 = b2 * xi - a2 * yi
        y[i] = yi
    return y, np.array([z0, z1])


class BandLimitedNoise:
    """Gaussian white noise through a 2nd-order Butterworth low-pass, scaled to the requested
    standard deviation and clipped to +/- bound (the seed's 'Gaussian noise (limited amplitude)').

    Generated on a fixed grid (grid_dt) in blocks as time advances and linearly interpolated,
    so the value at t does not depend on how often or how irregularly it is asked for.
    """

    def __init__(self, std, bandwidth_hz, bound, seed, grid_dt=0.005, block=2000):
        if std < 0.0 or bound < 0.0:
            raise ValueError('noise std and bound must be >= 0')
        nyquist = 0.5 / grid_dt
        if not (0.0 < bandwidth_hz < nyquist):
            raise ValueError(f'noise bandwidth must be in (0, {nyquist:g}) Hz, got {bandwidth_hz}')
        self.std, self.bound, self.grid_dt, self.block = float(std), float(bound), float(grid_dt), int(block)
        self._b, self._a = butter2_lowpass(bandwidth_hz / nyquist)
        # Output std of the filter for unit white input: sqrt(sum h^2) over the impulse response.
        impulse, _ = lfilter2(self._b, self._a, np.r_[1.0, np.zeros(20000)], np.zeros(2))
        self._gain = 1.0 / math.sqrt(float(np.sum(impulse ** 2)))
        self._rng = np.random.default_rng(seed)
        self._zi = np.zeros(2)
        self._values = np.zeros(0)

    def _extend(self, n_needed):
        while self._values.size < n_needed:
            white = self._rng.standard_normal(self.block)
            out, self._zi = lfilter2(self._b, self._a, white, self._zi)
            self._values = np.concatenate([self._values, np.clip(self.std * self._gain * out,
                                                                 -self.bound, self.bound)])

    def __call__(self, t):
        if t <= 0.0:
            t = 0.0
        k = t / self.grid_dt
        i = int(k)
        self._extend(i + 2)
        f = k - i
        return float((1.0 - f) * self._values[i] + f * self._values[i + 1])


class SumDisturbance:
    def __init__(self, parts):
        self.parts = list(parts)

    def __call__(self, t):
        return sum(p(t) for p in self.parts)

    @property
    def bound(self):
        return sum(p.bound for p in self.parts)
