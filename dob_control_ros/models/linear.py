"""Linear models: the matrix exponential, the zero-order hold and single-output pole placement (ROS-free, numpy only).

Here rather than scipy.linalg.expm so that a plant node that only steps a linear model does not import
scipy.linalg: 25 MiB of resident memory and 0.45 s of start-up on this machine (issue 13's footprint targets,
benchmarks/bench_node_footprint.py). The algorithm is the one scipy's documentation cites: scaling and squaring
with the [13/13] Pade approximant (Higham, "The scaling and squaring method for the matrix exponential revisited",
SIAM J. Matrix Anal. Appl. 26(4), 2005, without its lower-degree shortcuts), the scaling chosen from the norms of
A's powers (Al-Mohy and Higham, SIAM J. Matrix Anal. Appl. 31(3), 2009, Algorithm 5.1's eta_5, without its further
ell correction). test_linear_models.py checks it against a 40-digit exp (mpmath) and against scipy.linalg.expm.
"""
import math

import numpy as np

# Higham (2005), Table 2.3: the [13/13] Pade approximant is accurate to double precision for ||A||_1 <= theta_13
_THETA_13 = 5.371920351148152
_B13 = (64764752532480000.0, 32382376266240000.0, 7771770303897600.0, 1187353796428800.0, 129060195264000.0,
        10559470521600.0, 670442572800.0, 33522128640.0, 1323241920.0, 40840800.0, 960960.0, 16380.0, 182.0, 1.0)


def expm(A):
    """exp(A) of a square matrix (finite entries; ValueError otherwise)."""
    A = np.asarray(A, dtype=float)
    if A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise ValueError(f'expm: a square matrix expected, got shape {A.shape}')
    if not np.all(np.isfinite(A)):
        raise ValueError('expm: the matrix has non-finite entries')
    n = A.shape[0]
    # The scaling s from ||A^k||^(1/k) (Al-Mohy and Higham 2009, eta_5 of Algorithm 5.1) rather than ||A||: for a
    # non-normal matrix (the flexible arm's: 1/M2 = 331 in B) ||A|| overstates it, and each extra squaring costs
    # accuracy: at 0.1 s ||A||_1 gave 3.3e-13 against a 40-digit exp, eta_5 1.6e-15 (scipy 1.8e-15)
    A2 = A @ A
    A4 = A2 @ A2
    A6 = A4 @ A2
    A8 = A4 @ A4
    A10 = A8 @ A2

    def d(P, k):
        return float(np.linalg.norm(P, 1)) ** (1.0 / k)
    eta = min(max(d(A6, 6), d(A8, 8)), max(d(A8, 8), d(A10, 10)))
    s = max(0, int(math.ceil(math.log2(eta / _THETA_13)))) if eta > _THETA_13 else 0
    if s:
        A, A2, A4, A6 = A / 2.0 ** s, A2 / 4.0 ** s, A4 / 16.0 ** s, A6 / 64.0 ** s
    b = _B13
    eye = np.eye(n)
    U = A @ (A6 @ (b[13] * A6 + b[11] * A4 + b[9] * A2) + b[7] * A6 + b[5] * A4 + b[3] * A2 + b[1] * eye)
    V = A6 @ (b[12] * A6 + b[10] * A4 + b[8] * A2) + b[6] * A6 + b[4] * A4 + b[2] * A2 + b[0] * eye
    E = np.linalg.solve(V - U, V + U)
    for _ in range(s):
        E = E @ E
    return E


def zero_order_hold(A, inputs, dt):
    """(A_d, [G_d for each G of ``inputs``]) of x' = A x + sum G u_G with every u_G held over dt: the blocks of
    exp([[A, G_1 .. G_k], [0, 0]] dt) (exact for held inputs)."""
    if not (math.isfinite(dt) and dt > 0.0):
        raise ValueError(f'sample time must be finite and > 0, got {dt}')
    A = np.asarray(A, dtype=float)
    G = [np.asarray(g, dtype=float) for g in inputs]
    n = A.shape[0]
    widths = [g.shape[1] for g in G]
    M = np.zeros((n + sum(widths),) * 2)
    M[:n, :n] = A
    col = n
    for g, w in zip(G, widths):
        M[:n, col:col + w] = g
        col += w
    E = expm(M * dt)
    out, col = [], n
    for w in widths:
        out.append(E[:n, col:col + w])
        col += w
    return E[:n, :n], out


def single_output_observer_gain(A, c, poles):
    """L (n,) with eig(A - L c) = ``poles`` for one output row c (1 x n): Ackermann's formula on the dual pair,
    L = phi(A) O^-1 e_n with phi(s) = prod (s - p_i) and O = [c; c A; ...; c A^(n-1)]. With one output the gain
    is unique, so this is the gain scipy.signal.place_poles returns (test_linear_models.py), without scipy.signal in
    the process: 70 MiB of the wheeled robot's controller (issue 13, benchmarks/bench_node_footprint.py).
    ``poles``: n values, complex ones in conjugate pairs. ValueError if (A, c) is not observable."""
    A = np.asarray(A, dtype=float)
    c = np.asarray(c, dtype=float).reshape(1, -1)
    n = A.shape[0]
    if A.shape != (n, n) or c.shape[1] != n or not (np.all(np.isfinite(A)) and np.all(np.isfinite(c))):
        raise ValueError(f'observer gain: a finite square A and a matching output row expected, got {A.shape} and '
                         f'{c.shape}')
    poles = np.asarray(poles, dtype=complex).ravel()
    if poles.size != n or not np.all(np.isfinite(poles)):
        raise ValueError(f'observer gain: {n} finite poles expected, got {poles.size}')
    # Placed in the time scale s of the fastest eigenvalue or pole (A/s and poles/s, then L = s L_s): unscaled, the
    # rows c A^k grow like s^k and a harmonic observer of 100 rad/s looked unobservable (condition 4e14).
    scale = max(float(np.max(np.abs(np.linalg.eigvals(A)))) if n else 0.0, float(np.max(np.abs(poles))), 1e-300)
    A = A / scale
    coeffs = np.poly(poles / scale)
    if np.max(np.abs(coeffs.imag)) > 1e-9 * np.max(np.abs(coeffs)):
        raise ValueError('observer gain: complex poles must come in conjugate pairs')
    O = np.empty((n, n))
    row = c[0]
    for i in range(n):
        O[i] = row
        row = row @ A
    cond = np.linalg.cond(O)
    if cond > 1e12:
        raise ValueError(f'observer gain: the output does not observe the state (observability matrix condition '
                         f'{cond:.1e})')
    phi = np.zeros((n, n))
    for a in coeffs.real:                 # Horner: phi(A) = A^n + a_1 A^(n-1) + ... + a_n I
        phi = phi @ A + a * np.eye(n)
    return scale * (phi @ np.linalg.solve(O, np.eye(n)[:, -1]))
