"""The DRMPC's real-time iteration (controllers/drmpc.py, solver 'rti_hpipm+ipopt', issue 13): one Gauss-Newton QP
per tick, solved by HPIPM. Its QP is derived, not transcribed, so it is checked against finite differences of the
NLP itself; iterated it must reach the NLP's optimum; in the closed loop it must track as the full SQP does.
No timing here (benchmarks/bench_drmpc.py --solver rti_hpipm+ipopt --reference sqp_qrqp+ipopt prints it)."""
import numpy as np
import pytest

from dob_control_ros.controllers.drmpc import DisturbanceRejectionMPC, DrmpcParams

from test_drmpc import RMS_DOB2_MAX, SLOW_OK, U_R, closed_loop, diamond_value

RTI = 'rti_hpipm+ipopt'
PAR = np.array([0.4, -0.3, 0.25, U_R[0], U_R[1], 0.15])     # p_rf, theta_rf, v_r, w_r, d_hat


def make(N=80, solver=RTI, **kw):
    kw.setdefault('time_budget_fraction', SLOW_OK)
    return DisturbanceRejectionMPC(DrmpcParams(horizon_steps=N, solver=solver, **kw))


@pytest.fixture(scope='module')
def rti8():
    return make(8)


def _point(mpc, seed=3):
    """A plan near the local law's rollout, perturbed so that gaps and all rows are non-trivial."""
    z = mpc._cold_guess(PAR[0:3], U_R, PAR[5])
    return z + 0.05 * np.random.default_rng(seed).normal(size=z.size)


def test_the_qp_is_the_nlps_linearisation(rti8):
    """The QP's gradient is the NLP cost's (so J = ||R||^2 holds: the Gauss-Newton residuals are the cost's), its
    rows are the NLP's constraints and their Jacobian with the gap rows negated (HPIPM's A B -I), all to central
    differences of the NLP's own functions (step 1e-6: limits 1e-6, measured 3e-9 and 2e-10); its Hessian is
    positive semidefinite (Gauss-Newton: no convexification needed)."""
    mpc, rti = rti8, rti8._fast[1]
    z = _point(mpc)
    H, grad, A, gq = (np.asarray(v.full() if hasattr(v, 'full') else v, dtype=float) for v in rti._lin(z, PAR))
    J = lambda x: float(mpc._eval(x, PAR)[0])                                  # noqa: E731
    g = lambda x: rti._sign * np.asarray(mpc._eval(x, PAR)[1], float).ravel()   # noqa: E731
    h = 1e-6
    eye = np.eye(z.size)
    fd_grad = np.array([(J(z + h * e) - J(z - h * e)) / (2 * h) for e in eye])
    fd_jac = np.column_stack([(g(z + h * e) - g(z - h * e)) / (2 * h) for e in eye])
    assert np.abs(grad.ravel() - fd_grad).max() <= 1e-6 * max(1.0, np.abs(fd_grad).max())
    assert np.abs(A - fd_jac).max() <= 1e-6
    np.testing.assert_array_equal(gq.ravel(), g(z))
    assert np.linalg.eigvalsh(H).min() >= -1e-10
    # the residuals are the cost's (J = ||R||^2, the NLP's J written a second time as squares) and H is the
    # Gauss-Newton 2 R_z' R_z, R_z by central differences (measured 7e-11 relative; limit 1e-6)
    R = lambda x: np.asarray(rti.residuals(x, PAR), float).ravel()           # noqa: E731
    for x in (z, _point(mpc, seed=11)):
        assert abs(J(x) - float(R(x) @ R(x))) <= 1e-12 * max(1.0, J(x))
    Rz = np.column_stack([(R(z + h * e) - R(z - h * e)) / (2 * h) for e in eye])
    assert np.abs(H - 2.0 * Rz.T @ Rz).max() <= 1e-6 * np.abs(H).max()
    # the gap rows read x_{k+1} = A_k x_k + B_k u_k: -I on x_{k+1}
    gap = np.flatnonzero(rti._sign < 0)
    np.testing.assert_array_equal(A[gap[:3]][:, mpc._ix[1]], -np.eye(3))


@pytest.mark.parametrize('feasibility', [False, True])
def test_iterated_real_time_iterations_reach_the_nlp_optimum(rti8, feasibility):
    """Gauss-Newton converges to the NLP's local optimum: 30 iterations from the perturbed point close the gaps
    (limit 1e-9, measured 6e-17) and reach the plan of IPOPT from cold at tol 1e-10 (limit 1e-6 m/s, rad/s;
    measured 1.5e-8; with HPIPM at its speed_abs tolerances 1e-6 the iteration stopped 4.4e-4 away)."""
    mpc, rti = rti8, rti8._fast[1]
    ubg = mpc._ubg_on if feasibility else mpc._ubg_off
    z = _point(mpc)
    for _ in range(30):
        out = rti(z, PAR, mpc._lbg, ubg)
        assert rti.stats()['success'], rti.stats()
        z = out['x']
    gaps = np.asarray(mpc._eval(z, PAR)[1], float).ravel()[rti._sign < 0]
    assert np.abs(gaps).max() <= 1e-9
    ref = make(8, solver='ipopt', tol=1e-10)
    ref.feasibility_active = feasibility
    res = ref.solve(PAR[0:2], PAR[2], U_R, PAR[5])
    assert res.fallback == 'none', res.status
    assert np.abs(z[mpc._iu] - res.u_tilde_plan).max() <= 1e-6


@pytest.mark.parametrize('N', [80, 8])
def test_the_real_time_iteration_tracks_as_the_full_sqp(N):
    """200 ticks of the benchmark's closed loop (DOB2): every warm tick answered by one real-time iteration, no
    fallback, the commands inside the diamond, and the tracking RMS within 5 % of the full SQP's (measured: the
    same to 4 digits, 3.4e-4 m at N = 80 over 400 ticks)."""
    rms = {}
    for solver in (RTI, 'sqp_qrqp+ipopt'):
        mpc = make(N, solver=solver)
        out = closed_loop(mpc, 200)
        e = np.array([np.linalg.norm(o[0]) for o in out])
        rms[solver] = float(np.sqrt(np.mean(e[len(e) // 2:] ** 2)))
        assert all(diamond_value(o[3].command, mpc.params) <= 1.0 + 1e-12 for o in out)
        assert all(o[3].fallback == 'none' for o in out), solver
        if solver == RTI:
            used = [o[3].solver_used for o in out[1:]]
            assert used.count('rti_hpipm') == len(used), sorted(set(used))
    assert rms[RTI] < RMS_DOB2_MAX, rms
    assert abs(rms[RTI] - rms['sqp_qrqp+ipopt']) <= 0.05 * rms['sqp_qrqp+ipopt'], rms


def test_an_infeasible_real_time_iteration_is_retried_by_ipopt_and_falls_back_safely():
    """8 m behind with the terminal row on (||p_N|| <= epsilon = 0.37 m, unreachable at <= 1 m/s in 0.4 s): the
    QP has no solution, IPOPT retries from the same point and finds none either, and the tick flies the previous plan
    shifted, inside the diamond (never an unchecked QP answer)."""
    mpc = make(8)
    mpc.solve([0.1, 0.0], 0.0, U_R, 0.0)                  # a warm start
    mpc.feasibility_active = True
    res = mpc.solve([8.0, 0.0], 0.0, U_R, 0.0)
    assert res.status.startswith('rti_hpipm: hpipm'), res.status
    assert '; ipopt: Infeasible_Problem_Detected' in res.status, res.status
    assert res.fallback == 'shifted_plan', res.status
    assert diamond_value(res.command, mpc.params) <= 1.0 + 1e-12
    assert mpc.counters['retries'] == 1


def test_a_real_time_iteration_far_off_its_model_is_refused_and_ipopt_answers():
    """After a jump of the state (0.6 m, 0.8 rad off the plan it starts from) one Gauss-Newton step leaves shooting
    gaps of 1e-2 or more (measured 2.5e-2 at N = 8, 1.1e-2 at N = 80): above RTI_MAX_GAP the answer is refused
    and IPOPT solves the tick from the same point; the status names the gap."""
    from dob_control_ros.controllers.drmpc import RTI_MAX_GAP
    for N in (8, 80):
        mpc = make(N)
        mpc.solve([0.1, 0.0], 0.0, U_R, 0.0)
        mpc.solve([0.1, 0.0], 0.0, U_R, 0.0)
        res = mpc.solve([0.6, -0.4], 0.8, U_R, 0.3)
        assert f'> {RTI_MAX_GAP:g}; ipopt: Solve_Succeeded' in res.status, res.status
        assert (res.fallback, res.solver_used) == ('none', 'ipopt'), res.status
        assert diamond_value(res.command, mpc.params) <= 1.0 + 1e-12
