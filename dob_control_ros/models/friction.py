"""Joint friction of seed 003 (teleoperation simulation, model of its ref. [68]):

    tau_friction,i = F_c sgn(qd) [1 - exp(-qd^2 / v_s^2)] + F_s sgn(qd) exp(-qd^2 / v_s^2) + F_v qd

Coulomb F_c, static F_s, viscous F_v, Stribeck velocity v_s. It opposes the motion: the plant adds
-tau_friction to the joint torque. sgn is smoothed to tanh(qd / v_eps) so that a fixed-step
integrator does not chatter around qd = 0 (with v_eps much smaller than v_s the force-velocity curve is
the seed's everywhere except in a band of width ~v_eps around zero velocity).
"""
import math

import numpy as np


class StribeckFriction:
    def __init__(self, coulomb, static, viscous, stribeck_velocity, sign_velocity=1e-3):
        self.fc = np.atleast_1d(np.asarray(coulomb, dtype=float))
        self.fs = np.atleast_1d(np.asarray(static, dtype=float))
        self.fv = np.atleast_1d(np.asarray(viscous, dtype=float))
        self.vs = np.atleast_1d(np.asarray(stribeck_velocity, dtype=float))
        self.v_eps = float(sign_velocity)
        for name, v in (('coulomb', self.fc), ('static', self.fs), ('viscous', self.fv)):
            if np.any(~np.isfinite(v)) or np.any(v < 0.0):
                raise ValueError(f'friction {name} coefficients must be finite and >= 0, got {v}')
        if np.any(~np.isfinite(self.vs)) or np.any(self.vs <= 0.0):
            raise ValueError(f'friction Stribeck velocities must be > 0, got {self.vs}')
        if not self.v_eps > 0.0:
            raise ValueError(f'friction sign_velocity must be > 0, got {self.v_eps}')
        try:
            fc, fs, fv, vs = np.broadcast_arrays(self.fc, self.fs, self.fv, self.vs)
        except ValueError:
            self._per_joint = ()        # sizes that do not broadcast: numpy raises in torque(), as before
        else:
            self._per_joint = tuple(zip(fc.tolist(), (fs - fc).tolist(), fv.tolist(), (1.0 / vs).tolist()))

    def torque(self, qd):
        """tau_friction(qd): the friction magnitude law of the seed (the plant applies its negative), written
        sgn (F_c + (F_s - F_c) e) + F_v qd. A joint vector of the model's size goes through scalar math: the
        plant calls this 8 times per 2 kHz step, and numpy's per-call overhead on 6 elements made it 10 us
        per call against 3.7 us (benchmarks/bench_arm_tick.py prints both)."""
        qd = np.asarray(qd, dtype=float)
        if qd.ndim == 1 and qd.shape[0] == len(self._per_joint):
            th, ex, ive = math.tanh, math.exp, 1.0 / self.v_eps
            return np.array([th(v * ive) * (c + d * ex(-(v * iv) ** 2)) + w * v
                             for v, (c, d, w, iv) in zip(qd.tolist(), self._per_joint)])
        x = qd / self.vs
        return np.tanh(qd / self.v_eps) * (self.fc + (self.fs - self.fc) * np.exp(-x * x)) + self.fv * qd

    @property
    def max_slope(self):
        """Largest d tau / d qd (near qd = 0, from the smoothed sign): sets the integrator step."""
        return float(np.max(self.fs / self.v_eps + self.fv))
