"""Compliant contact of a robot point with a half-space (seed 001's obstacle and "egg"). No ROS.

The obstacle occupies the half-space n . (p - p0) < 0 (plane through p0, unit normal n pointing out of
the obstacle into free space). A point p moving with velocity v penetrates by delta = -n . (p - p0);
while delta > 0 the obstacle pushes back along n with a Kelvin-Voigt (spring-damper) normal force

    f_n = max(0, k delta - d n . v),        f = f_n n          (force on the robot, world frame)

clipped at zero so the damper never pulls (no adhesion). No friction: the tangential force is zero.
The joint torque on the robot is J^T f with J the point's 3 x n translational Jacobian.

A fragile object has a crushing force: once f_n exceeds ``break_force`` the object is broken and exerts
no force from then on (``broken``; the node checks it after each integration step, not inside the
integrator's stages, so an RK4 step stays smooth).
"""
import math

import numpy as np


class PlaneContact:
    def __init__(self, point, normal, stiffness, damping=0.0, break_force=math.inf):
        p0 = np.asarray(point, dtype=float)
        nv = np.asarray(normal, dtype=float)
        if p0.shape != (3,) or not np.all(np.isfinite(p0)):
            raise ValueError(f'contact plane point must be a finite 3-vector, got {point!r}')
        if nv.shape != (3,) or not np.all(np.isfinite(nv)) or np.linalg.norm(nv) < 1e-9:
            raise ValueError(f'contact plane normal must be a finite non-zero 3-vector, got {normal!r}')
        for name, v in (('stiffness', stiffness), ('damping', damping)):
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f'contact {name} must be finite and >= 0, got {v}')
        if not stiffness > 0.0:
            raise ValueError(f'contact stiffness must be > 0, got {stiffness}')
        if not (break_force > 0.0):
            raise ValueError(f'contact break_force must be > 0 (inf = unbreakable), got {break_force}')
        self.p0, self.n = p0, nv / np.linalg.norm(nv)
        self.k, self.d, self.break_force = float(stiffness), float(damping), float(break_force)
        self.broken = False

    def penetration(self, p):
        return float(-self.n @ (np.asarray(p) - self.p0))

    def normal_force(self, p, v):
        """f_n >= 0 (N) at point p with velocity v; 0 out of contact or once broken."""
        if self.broken:
            return 0.0
        delta = self.penetration(p)
        if delta <= 0.0:
            return 0.0
        return max(0.0, self.k * delta - self.d * float(self.n @ v))

    def force(self, p, v):
        """Force on the robot (world frame)."""
        return self.normal_force(p, v) * self.n

    def update_broken(self, p, v):
        """After a step: mark the object broken if the force exceeds the crushing force. True if it broke now."""
        if not self.broken and self.normal_force(p, v) > self.break_force:
            self.broken = True
            return True
        return False
