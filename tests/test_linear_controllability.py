"""Linear model (Appendix A), controllability (Section 4), LQR (Section 5.1)."""

import numpy as np
import pytest
import scipy.linalg

from hexfail_mj.analysis.airframe import PAPER
from hexfail_mj.analysis.allocation import allocate
from hexfail_mj.analysis.classification import PAPER_CASES as CASE_MOTORS
from hexfail_mj.analysis.controllability import (
    controllability_matrix,
    controllable_initial_condition,
    controllable_subspace,
    ctrb_rank,
    in_subspace,
    is_stabilizable,
    pbh_deficiency,
    uncontrollable_modes,
)
from hexfail_mj.analysis.dynamics import eom, omega_R
from hexfail_mj.analysis.linear_model import input_matrix, state_matrix
from hexfail_mj.analysis.lqr import PAPER_Q, PAPER_R, NotStabilizableError, design_lqr
from hexfail_mj.analysis.motors import rotor_indices
from hexfail_mj.analysis.trim import find_trim

#: Table 1's thrust factor b [N s^2], arm l [m] and drag factor d [N m s^2] (every rotor alike).
TABLE1_B, TABLE1_L, TABLE1_D = 2.98e-5, 0.5, 1.140e-7

#: The paper's cases as 0-based rotor indices, for the internals (trim, allocation, controller).
PAPER_CASES = {k: rotor_indices(v, 6) for k, v in CASE_MOTORS.items()}


def e(i):
    """Standard basis e_i of Eq 45 (1-based like the paper)."""
    v = np.zeros(12)
    v[i - 1] = 1.0
    return v


def fd_jacobians(p, trim, h=1e-6):
    """Central-difference Jacobians of A1-A12 at the trim (u = u_FM)."""
    u0 = p.mixer() @ trim.omega_sq
    wR = omega_R(trim.omega, p)
    x0 = np.zeros(12)
    A = np.column_stack(
        [(eom(x0 + h * e(j + 1), u0, p, wR) - eom(x0 - h * e(j + 1), u0, p, wR)) / (2 * h) for j in range(12)]
    )
    B = np.column_stack(
        [(eom(x0, u0 + h * np.eye(4)[j], p, wR) - eom(x0, u0 - h * np.eye(4)[j], p, wR)) / (2 * h) for j in range(4)]
    )
    return A, B, wR


def test_A_B_equal_finite_difference_jacobian_healthy(p):
    """Eq A15-A21 are the Jacobian of A1-A12 at hover (Case 0)."""
    A, B, wR = fd_jacobians(p, find_trim((), p))
    assert wR == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_allclose(A, state_matrix(p), atol=1e-7)
    np.testing.assert_allclose(B, input_matrix(p), rtol=1e-7, atol=1e-9)


@pytest.mark.parametrize("case", [1, 3, 5])
def test_A_with_gyroscopic_term_equals_jacobian(case):
    """With J_r != 0 a spinning trim (Omega_R != 0) adds the Eq 15 coupling; A15 omits it."""
    p = PAPER.replace(J_r=3.357e-5)
    trim = find_trim(PAPER_CASES[case], p)
    A, B, wR = fd_jacobians(p, trim)
    np.testing.assert_allclose(A, state_matrix(p, omega_R=wR), atol=1e-6)
    if case in (3, 5):
        assert abs(wR) > 100 and not np.allclose(A, state_matrix(p), atol=1e-3)


def test_A_eigenvalues_section_433(p):
    """Ten eigenvalues at 0 and two at -K_T/m (Section 4.3.3)."""
    ev = np.sort(np.linalg.eigvals(state_matrix(p)).real)
    assert np.sum(np.abs(ev) < 1e-12) == 10
    np.testing.assert_allclose(ev[:2], -p.K_T / p.m, rtol=1e-9)


def Bc(p, case):
    a = allocate(find_trim(PAPER_CASES[case], p), p)
    return input_matrix(p) @ a.realised


def test_case0_fully_controllable_eq42(p):
    A = state_matrix(p)
    np.testing.assert_allclose(Bc(p, 0), input_matrix(p), rtol=1e-12, atol=1e-9)  # Eq 42: B_c = B (entries ~1e2)
    assert ctrb_rank(A, Bc(p, 0)) == 12


def test_controllability_matrix_equals_python_control_ctrb(p):
    """Eq 42's U as built here is python-control's ctrb, number for number, for
    every failure set that has an allocation (and for a random pair)."""
    import itertools

    import control

    from hexfail_mj.analysis.allocation import NoAllocationError
    from hexfail_mj.analysis.trim import NoHoverTrimError

    A = state_matrix(p)
    checked = 0
    for k in range(0, 7):
        for failed in itertools.combinations(range(6), k):
            try:
                B = input_matrix(p) @ allocate(find_trim(failed, p), p).realised
            except (NoHoverTrimError, NoAllocationError):
                continue
            np.testing.assert_array_equal(controllability_matrix(A, B), control.ctrb(A, B))
            checked += 1
    assert checked == 1 + 9 + 8  # healthy, yaw_balanced, yaw_spinning (the allocatable sets)
    rng = np.random.default_rng(0)
    A, B = rng.normal(size=(5, 5)), rng.normal(size=(5, 2))
    np.testing.assert_array_equal(controllability_matrix(A, B), control.ctrb(A, B))
    with pytest.raises(ValueError, match="A must be 5 x 5"):
        controllability_matrix(np.eye(4), B)


@pytest.mark.parametrize("case", [1, 2, 3, 5])
def test_rank_U_is_10(p, case):
    """Section 4.3.3: rank(U) = 10 for Cases 1/2; likewise Cases 3 (yaw released) and 5."""
    assert ctrb_rank(state_matrix(p), Bc(p, case)) == 10


@pytest.mark.parametrize("case", [1, 2, 5])
def test_not_stabilisable_uncontrollable_modes_at_zero(p, case):
    """Section 4.3.3: the uncontrollable eigenvalues are the zeros; not stabilisable."""
    A, B = state_matrix(p), Bc(p, case)
    modes = uncontrollable_modes(A, B)
    assert len(modes) == 2 and np.all(np.abs(modes) < 1e-8)
    # Eq 44 at lambda = 0: one missing rank, the uncontrollable part psi-dot = r,
    # r-dot = 0 (Case 5: a combination with w, z) is a Jordan chain with one eigenvector
    assert pbh_deficiency(A, B, 0.0) == 1
    # PBH at -K_T/m = -1.3e-5 is ill-posed: beside the Jordan chain at 0 its
    # smallest singular value is ~lambda^2 = 2e-10; the Kalman decomposition
    # (uncontrollable_modes) is what tells the two stable modes apart
    assert not np.any(np.abs(modes + p.K_T / p.m) < 1e-9)
    assert not is_stabilizable(A, B)


def test_controllable_subspace_eq45(p):
    """R(U) of Case 1 equals Sp{e1, e2, e3, r4, r5, e7, e8, e9, r10, r11} (Eq 45)."""
    c = TABLE1_D / (TABLE1_B * TABLE1_L * p.Izz)
    r4 = e(4) - c * p.Ixx * e(6)
    r5 = e(5) - np.sqrt(3) * c * p.Iyy * e(6)
    r10 = e(10) - c * p.Ixx * e(12)
    r11 = e(11) - np.sqrt(3) * c * p.Iyy * e(12)
    basis = controllable_subspace(state_matrix(p), Bc(p, 1))
    assert basis.shape[1] == 10
    for v in (e(1), e(2), e(3), r4, r5, e(7), e(8), e(9), r10, r11):
        assert in_subspace(basis, v)
    assert not in_subspace(basis, e(6)) and not in_subspace(basis, e(12))


def test_controllable_subspace_eq47_has_e5_not_r5(p):
    """Case 5: R(U) = Sp{e1, e2, r3, e4, e5, e7, e8, r9, e10, e11}; Eq 47 prints
    r_{5_1} (Case 1's vector) in place of e5 (erratum E6)."""
    k = TABLE1_D * p.m / (TABLE1_B * p.Izz)
    r3 = e(3) + k * e(6)
    r9 = e(9) + k * e(12)
    basis = controllable_subspace(state_matrix(p), Bc(p, 5))
    assert basis.shape[1] == 10
    for v in (e(1), e(2), r3, e(4), e(5), e(7), e(8), r9, e(10), e(11)):
        assert in_subspace(basis, v)
    c = TABLE1_D / (TABLE1_B * TABLE1_L * p.Izz)
    r5_1 = e(5) - np.sqrt(3) * c * p.Iyy * e(6)
    assert not in_subspace(basis, r5_1)


@pytest.mark.parametrize("case", [1, 5])
def test_controllable_initial_condition(p, case):
    """Sections 5.3.2 and 5.6.2: psi0, r0 chosen so that x0 lies in R(U)."""
    from hexfail_mj.analysis.simulate import PAPER_X0

    A, B = state_matrix(p), Bc(p, case)
    x0 = controllable_initial_condition(PAPER_X0, A, B)
    assert in_subspace(controllable_subspace(A, B), x0)
    np.testing.assert_array_equal(np.delete(x0, [5, 11]), np.delete(PAPER_X0, [5, 11]))
    if case == 5:  # psi0 = (d m / b Izz) z0, r0 = (d m / b Izz) w0
        k = TABLE1_D * p.m / (TABLE1_B * p.Izz)
        assert x0[5] == pytest.approx(k * PAPER_X0[2]) and x0[11] == pytest.approx(k * PAPER_X0[8])


def test_lqr_stabilises_case0(K, p):
    A, B = state_matrix(p), input_matrix(p)
    assert np.all(np.linalg.eigvals(A - B @ K).real < 0)


def test_lqr_gain_and_cost_identity(p):
    """K = R^-1 B^T P with P the CARE solution (Section 5.1), and the LQR cost of the
    closed loop from x0 equals x0^T P x0 (integral of x^T (Q + K^T R K) x)."""
    d = design_lqr(p=p)
    A, B = state_matrix(p), input_matrix(p)
    P = scipy.linalg.solve_continuous_are(A, B, PAPER_Q, PAPER_R)
    np.testing.assert_allclose(d.P, P, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(d.K, np.linalg.solve(PAPER_R, B.T @ P), rtol=1e-8, atol=1e-10)
    from hexfail_mj.analysis.simulate import PAPER_X0

    Acl = A - B @ d.K
    W = scipy.linalg.solve_continuous_lyapunov(Acl.T, -(PAPER_Q + d.K.T @ PAPER_R @ d.K))
    assert PAPER_X0 @ W @ PAPER_X0 == pytest.approx(PAPER_X0 @ P @ PAPER_X0, rel=1e-8)


def test_lqr_gain_equals_python_control(p):
    """design_lqr solves the CARE itself (importing python-control costs every flight a
    second at start-up); python-control's lqr gives the same gain, Riccati solution and poles."""
    import control

    d = design_lqr(p=p)
    K, P, poles = control.lqr(state_matrix(p), input_matrix(p), PAPER_Q, PAPER_R)
    np.testing.assert_allclose(d.K, K, rtol=1e-9, atol=1e-10)
    np.testing.assert_allclose(d.P, P, rtol=1e-9, atol=1e-10)
    np.testing.assert_allclose(np.sort_complex(d.poles), np.sort_complex(np.asarray(poles)), rtol=1e-9)


def test_lqr_refuses_uncontrollable_pair(p):
    """python-control's lqr does not raise on this pair; design_lqr does."""
    with pytest.raises(NotStabilizableError):
        design_lqr(state_matrix(p), Bc(p, 1))


def test_a_kept_lqr_design_is_the_one_of_its_own_matrices(p):
    """design_lqr keeps its designs (every flight asks again): the same (A, B, Q, R) returns the first design,
    read-only; a Q that differs in one entry gets its own gain, equal to python-control's for that Q; an
    uncontrollable pair raises every time."""
    import control

    from hexfail_mj.analysis.lqr import _design

    first = design_lqr(p=p)
    assert design_lqr(state_matrix(p), input_matrix(p).copy(), PAPER_Q.copy(), PAPER_R) is first
    assert not first.K.flags.writeable
    with pytest.raises(ValueError, match="read-only"):
        first.K[0, 0] = 0.0
    np.testing.assert_array_equal(first.K, _design.__wrapped__(state_matrix(p), input_matrix(p), PAPER_Q, PAPER_R).K)
    Q = PAPER_Q.copy()
    Q[5, 5] = 4.0
    other = design_lqr(state_matrix(p), input_matrix(p), Q, PAPER_R)
    np.testing.assert_allclose(other.K, control.lqr(state_matrix(p), input_matrix(p), Q, PAPER_R)[0], rtol=1e-9,
                               atol=1e-10)  # fmt: skip
    assert np.abs(other.K - first.K).max() > 1e-3
    for _ in range(2):
        with pytest.raises(NotStabilizableError, match="not stabilisable"):
            design_lqr(state_matrix(p), Bc(p, 1))
    from hexfail_mj.analysis.actuator_lqr import design_actuator_lqr

    kept_one = design_actuator_lqr(p, 1000.0, PAPER_Q)
    assert design_actuator_lqr(p, 1000.0, PAPER_Q.copy()) is kept_one
    listed = design_actuator_lqr(p, 1000.0, PAPER_Q.tolist())  # not hashable, not an array: computed, not kept
    np.testing.assert_array_equal(listed.K_x, kept_one.K_x)


def test_lqr_decouples_yaw(K):
    """Thrust/roll/pitch rows have no psi or r gain: yaw loss leaves them intact."""
    assert np.abs(K[:3, [5, 11]]).max() < 1e-9


def test_A18_A19_are_B_times_W(p):
    """B_Omega_r of A18-A19 (with the typos of E8 corrected) is B_FM W_k (Eq 31)."""
    from hexfail_mj.analysis.linear_model import input_matrix_rotors
    from hexfail_mj.analysis.transformation import linear_transformation

    t = find_trim((), p)
    w3 = t.omega_r**3
    Bw = input_matrix_rotors(p, linear_transformation(t.omega_r, np.ones(6), p))
    b, l, d, r3 = TABLE1_B, TABLE1_L, TABLE1_D, np.sqrt(3)
    np.testing.assert_allclose(Bw[8], -4 * b * w3 / p.m, rtol=1e-12)  # A18
    np.testing.assert_allclose(Bw[9], np.array([2, 4, 2, -2, -4, -2]) * b * l * w3 / p.Ixx, rtol=1e-12)
    np.testing.assert_allclose(Bw[10], np.array([2, 0, -2, -2, 0, 2]) * r3 * b * l * w3 / p.Iyy, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(Bw[11], np.array([4, -4, 4, -4, 4, -4]) * d * w3 / p.Izz, rtol=1e-12)
