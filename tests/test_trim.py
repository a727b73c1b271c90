"""Hover re-trim (Eq 24-29) and the max-min rule, against every trim the paper gives."""

import itertools
import math

import numpy as np
import pytest
from scipy.optimize import linprog

from hexfail_mj.analysis.classification import PAPER_CASES as CASE_MOTORS
from hexfail_mj.analysis.motors import rotor_indices
from hexfail_mj.analysis.trim import NoHoverTrimError, find_trim

#: Table 1's thrust factor b [N s^2], arm l [m] and drag factor d [N m s^2] (every rotor alike).
TABLE1_B, TABLE1_L, TABLE1_D = 2.98e-5, 0.5, 1.140e-7

#: The paper's cases as 0-based rotor indices, for the internals (trim, allocation, controller).
PAPER_CASES = {k: rotor_indices(v, 6) for k, v in CASE_MOTORS.items()}


def omega_of(p, n):
    """Omega = Omega_r^2 with Omega_r = (m g / (n b))^(1/4)."""
    return math.sqrt(p.m * p.g / (n * TABLE1_B))


def test_case0_all_equal(p):
    t = find_trim((), p)
    assert t.yaw == "balanced"
    np.testing.assert_allclose(t.omega, omega_of(p, 6), rtol=1e-9)


@pytest.mark.parametrize("failed", [PAPER_CASES[1], PAPER_CASES[2]])
def test_case1_and_2_switch_off_opposite_motor(p, failed):
    # Section 4.3.1: (0, W, W, 0, W, W) with Omega_r = (m g / 4 b)^(1/4)
    t = find_trim(failed, p)
    assert t.yaw == "balanced"
    np.testing.assert_allclose(t.omega, np.array([0, 1, 1, 0, 1, 1]) * omega_of(p, 4), rtol=1e-9, atol=1e-9)
    assert t.forced_off == ((3,) if failed == (0,) else ())
    assert abs(t.residual_yaw_torque) < 1e-12


def test_case3_released_trim(p):
    # Section 4.5.3: Omega_r = (0, 2^(1/4), 0, 1, 1, 1) (m g / 5 b)^(1/4)
    t = find_trim(PAPER_CASES[3], p)
    assert t.yaw == "released"
    np.testing.assert_allclose(
        t.omega_r, np.array([0, 2**0.25, 0, 1, 1, 1]) * (p.weight / (5 * TABLE1_B)) ** 0.25, rtol=1e-9, atol=1e-9
    )
    # its yaw torque: d (-2 - 1 + 1 - 1) m g / (5 b) = -3/5 (d/b) m g
    assert t.residual_yaw_torque == pytest.approx(-0.6 * TABLE1_D / TABLE1_B * p.weight, rel=1e-9)


def test_case3_balanced_trim_is_rank_deficient(p):
    # Section 4.5.1-4.5.2: the balanced trim spins only motors 2 and 5 (rank W_13 = 2)
    t = find_trim(PAPER_CASES[3], p, allow_yaw_release=False)
    np.testing.assert_allclose(t.omega, np.array([0, 1, 0, 0, 1, 0]) * omega_of(p, 2), rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("case", [4, 6])
def test_case4_and_6_only_motors_3_and_6(p, case):
    # Sections 4.6.1, 4.7.2: only motors 3 and 6, Omega_r = (m g / 2 b)^(1/4)
    t = find_trim(PAPER_CASES[case], p)
    np.testing.assert_allclose(t.omega, np.array([0, 0, 1, 0, 0, 1]) * omega_of(p, 2), rtol=1e-9, atol=1e-9)


def test_case5_released_trim(p):
    # Section 4.7.1: (0, 1, 0, 1, 0, 1) (m g / 3 b)^(1/4), residual yaw -(d/b) m g
    t = find_trim(PAPER_CASES[5], p)
    assert t.yaw == "released"
    np.testing.assert_allclose(t.omega, np.array([0, 1, 0, 1, 0, 1]) * omega_of(p, 3), rtol=1e-9, atol=1e-9)
    assert t.residual_yaw_torque == pytest.approx(-TABLE1_D / TABLE1_B * p.weight, rel=1e-9)
    with pytest.raises(NoHoverTrimError):
        find_trim(PAPER_CASES[5], p, allow_yaw_release=False)


def test_case7_infeasible(p):
    # Section 4.7.3: no non-negative trim even with yaw released
    with pytest.raises(NoHoverTrimError, match="1,2,3"):
        find_trim(PAPER_CASES[7], p)


@pytest.mark.parametrize("failed", [c for k in range(0, 4) for c in itertools.combinations(range(6), k)])
def test_every_trim_hovers(p, failed):
    """Eq 26-27 (or Eq 29 when released): thrust m g, no roll/pitch moment, t >= 0."""
    try:
        t = find_trim(failed, p)
    except NoHoverTrimError:
        return
    W = p.mixer()
    u = W @ t.omega_sq
    assert u[0] == pytest.approx(p.weight, rel=1e-9)
    assert abs(u[1]) < 1e-9 and abs(u[2]) < 1e-9
    if t.yaw == "balanced":
        assert abs(u[3]) < 1e-12
    assert np.all(t.omega_sq >= 0) and np.all(t.omega_sq[list(failed)] == 0)


@pytest.mark.parametrize("failed", [(), (0,), (0, 2), (0, 2, 4), (1, 4)])
def test_trim_maximises_smallest_thrust(p, failed):
    """No feasible trim of the same kind has a larger smallest thrust on the non-forced rotors.

    Vertices of the trim polytope found with random objectives are feasible
    trims; none may beat the chosen one (it is the LP optimum).
    """
    t = find_trim(failed, p)
    W = p.mixer()[: 4 if t.yaw == "balanced" else 3]
    rhs = np.array([p.weight, 0, 0, 0])[: W.shape[0]]
    free = [i for i in range(6) if i not in failed and i not in t.forced_off]
    best = t.omega_sq[free].min()
    rng = np.random.default_rng(0)
    bounds = [(0, 0) if i in failed else (0, None) for i in range(6)]
    for _ in range(30):
        r = linprog(
            rng.normal(size=6),
            A_eq=W / W.max(axis=1, keepdims=True),
            b_eq=rhs / W.max(axis=1),
            bounds=bounds,
            method="highs",
        )
        if r.status == 0:
            assert r.x[free].min() <= best * (1 + 1e-9)


def test_eq28_null_space_basis(p):
    """N(W-bar_2) = Sp{n1, n2, n3}: the three opposite pairs (Eq 28)."""
    W2 = p.mixer()[1:]
    n = np.array([[1, 0, 0, 1, 0, 0], [0, 1, 0, 0, 1, 0], [0, 0, 1, 0, 0, 1]], dtype=float)
    np.testing.assert_allclose(W2 @ n.T, 0, atol=1e-20)
    assert np.linalg.matrix_rank(W2) == 3


def test_eq29_null_space_basis_and_case_combinations(p):
    """N(W-bar_2') = Sp{n1', n2', n3', n4'} (Eq 29) and the paper's coefficient choices.

    The combinations give the vector of Eq 24, i.e. Omega_r^4, and the paper's
    Case 7 vector prints -W for motor 6 where n2' - n3' + n4' gives +W (E12)."""
    W2p = p.mixer()[1:3]
    n = np.array([[1, -1, 1, 0, 0, 0], [1, 0, 0, 1, 0, 0], [0, 1, 0, 0, 1, 0], [-1, 1, 0, 0, 0, 1]], dtype=float)
    np.testing.assert_allclose(W2p @ n.T, 0, atol=1e-20)
    assert np.linalg.matrix_rank(n) == 4
    np.testing.assert_array_equal(np.array([0, 1, 1, 1]) @ n, [0, 2, 0, 1, 1, 1])  # Case 3: 2 = (2^(1/4))^4
    np.testing.assert_array_equal(np.array([0, 1, 0, 1]) @ n, [0, 1, 0, 1, 0, 1])  # Case 5
    np.testing.assert_array_equal(np.array([1, 0, 0, 1]) @ n, [0, 0, 1, 0, 0, 1])  # Case 4
    np.testing.assert_array_equal(np.array([0, 1, -1, 1]) @ n, [0, 0, 0, 1, -1, 1])  # Case 7 (printed ..., -1)


def test_a_kept_trim_is_the_one_computed_for_its_own_arguments(p):
    """find_trim keeps its trims (every flight and model asks again): what it returns again is the
    first answer, read-only so that no caller changes another's; an airframe or an argument that
    differs in anything gets its own trim, and a set without one raises every time."""
    import dataclasses

    from hexfail_mj.analysis.trim import _trim

    first, again = find_trim((0,), p), find_trim([0, 0], p)
    assert again is first and not first.omega_sq.flags.writeable
    with pytest.raises(ValueError, match="read-only"):
        first.omega_sq[1] = 0.0
    fresh = _trim.__wrapped__((0,), p, True, None, None)  # computed, not kept
    np.testing.assert_array_equal(first.omega_sq, fresh.omega_sq)
    assert fresh.omega_sq.flags.writeable
    # Case 1's trim needs 4 rotors at sqrt(m g / (4 b)): a limit just below it has no hover, one above does
    need = omega_of(p, 4)
    slower = dataclasses.replace(p, omega_max=0.999 * need)
    for _ in range(2):
        with pytest.raises(NoHoverTrimError, match="rotor speeds <= "):
            find_trim((0,), slower)
    assert find_trim((0,), dataclasses.replace(p, omega_max=1.001 * need)).yaw == "balanced"
    half = find_trim((0,), p, effectiveness=np.r_[1.0, 1.0, 1.0, 1.0, 1.0, 0.5])
    assert half is not first and not half.effectiveness.flags.writeable
    stuck = find_trim((0,), p, stuck={0: 0.25 * float(first.omega_sq[1])})
    assert stuck.omega_sq[0] > 0.0 and stuck is not first
