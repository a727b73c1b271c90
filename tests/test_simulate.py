"""Paper-equation simulations against the behaviours Section 5 reports."""

import numpy as np
import pytest

from hexfail_mj.analysis.classification import PAPER_CASES as CASE_MOTORS
from hexfail_mj.analysis.controller import make_controller
from hexfail_mj.analysis.motors import rotor_indices
from hexfail_mj.analysis.simulate import PAPER_X0, simulate_linear, simulate_nonlinear
from hexfail_mj.reproduce import main as reproduce_main
from hexfail_mj.reproduce import run_scenario

#: Table 1's thrust factor b [N s^2], arm l [m] and drag factor d [N m s^2] (every rotor alike).
TABLE1_B, TABLE1_L, TABLE1_D = 2.98e-5, 0.5, 1.140e-7

#: The paper's cases as 0-based rotor indices, for the internals (trim, allocation, controller).
PAPER_CASES = {k: rotor_indices(v, 6) for k, v in CASE_MOTORS.items()}


def test_section51_initial_offset():
    np.testing.assert_array_equal(PAPER_X0, [0, 0, 0.1, 0.05, -0.05, 0.1, 0.01, -0.01, 0.1, 0, 0, 0])


def test_case0_linear_converges(p):
    """Section 5.2 (Figures 6-8): all states converge, du = du_c."""
    r = simulate_linear(make_controller((), p), p, t_end_s=15.0)
    assert np.abs(r.x[-1]).max() < 1e-4
    np.testing.assert_allclose(r.du, r.du_c, atol=1e-12)


def test_case2_linear_psi_constant_others_converge(p):
    """Section 5.3.1 (Figure 9): all states converge except psi, which stays
    constant while r converges. The text says dM_psi "remains at zero"; by
    Eq 41/43 the realised yaw moment is the coupling W_k2 W_k1^+ du, about 1%
    of dM_phi: zero on the paper's plot, not exactly."""
    c = make_controller(PAPER_CASES[2], p)
    r = simulate_linear(c, p, t_end_s=15.0)
    assert np.abs(np.delete(r.x[-1], 5)).max() < 1e-4
    assert r.x[-1, 5] == pytest.approx(PAPER_X0[5], abs=1e-3)
    np.testing.assert_allclose(r.du[:, 3], r.du_c[:, :3] @ c.allocation.realised[3, :3], atol=1e-15)
    assert np.abs(r.du[:, 3]).max() < 0.02 * np.abs(r.du[:, 1:3]).max()
    np.testing.assert_array_equal(r.omega[:, [0, 3]], 0)


def test_case1_controllable_ic_converges_including_psi(p):
    """Section 5.3.2 (Figure 12): from the controllable initial condition psi converges too."""
    rec, _ = run_scenario(CASE_MOTORS[1], "linear", True, 15.0, p)
    assert np.abs(rec.x[-1]).max() < 1e-4


def test_case3_linear_r_constant_psi_diverges(p):
    """Section 5.4: r converges to a nonzero constant and psi diverges."""
    r = simulate_linear(make_controller(PAPER_CASES[3], p), p, t_end_s=20.0)
    assert abs(r.x[-1, 11]) > 1e-3 and r.x[-1, 11] == pytest.approx(r.x[-200, 11], rel=1e-3)
    assert abs(r.x[-1, 5]) > abs(r.x[len(r.t_s) // 2, 5]) + 1e-3
    assert np.abs(np.delete(r.x[-1], [5, 11])).max() < 1e-4


def test_case4_linear_diverges(p):
    """Section 5.5 (Figure 18): all states diverge."""
    rec, _ = run_scenario(CASE_MOTORS[4], "linear", False, 10.0, p)
    assert np.linalg.norm(rec.x[-1, 0:3]) > 1.0


def test_case3_nonlinear_spins_holds_position(p):
    """Section 5.7.3: psi diverges severely, the position stays steady."""
    c = make_controller(PAPER_CASES[3], p)
    r = simulate_nonlinear(c, p, t_end_s=5.0, rtol=1e-8, atol=1e-10, n_points=51)
    # r grows at the trim's residual torque over Izz: -0.6 (d/b) m g / Izz
    assert r.x[-1, 11] == pytest.approx(-0.6 * TABLE1_D / TABLE1_B * p.weight / p.Izz * 5.0, rel=0.02)
    assert np.linalg.norm(r.x[-1, 0:3]) < 0.01


def test_case3_eq38_loses_the_vehicle_eq40_keeps_it(p):
    """Erratum E9: fighting the trim's residual yaw torque with Eq 38 (the
    printed A24) drifts the vehicle metres away; releasing yaw (Eq 40, the
    paper's text and figures) holds it within a centimetre. 5 s: |pos| of Eq 40 is 3.6 mm at 5 s as at 6 s
    (below 1 cm from 3.5 s on), Eq 38's 121 m (past 1 m from 0.5 s on)."""
    keep = simulate_nonlinear(make_controller(PAPER_CASES[3], p), p, t_end_s=5.0, rtol=1e-8, atol=1e-10, n_points=6)
    fight = simulate_nonlinear(
        make_controller(PAPER_CASES[3], p, yaw_policy="fight"), p, t_end_s=5.0, rtol=1e-8, atol=1e-10, n_points=6
    )
    assert np.linalg.norm(keep.x[-1, 0:3]) < 0.01
    assert np.linalg.norm(fight.x[-1, 0:3]) > 1.0


def test_lvlh_position_error_stalls_when_spinning(p):
    """The literal LVLH position error leaves a steady offset once psi spins
    (docs/method.md); the heading-frame error converges. 6 s: the LVLH offset stalls at 0.084 m from 2 s on;
    the heading-frame error is 0.17 mm at 6 s (0.02 mm at 8 s, under 1 mm from 4.5 s on)."""
    kw = dict(t_end_s=6.0, rtol=1e-8, atol=1e-10, n_points=7)
    head = simulate_nonlinear(make_controller(PAPER_CASES[5], p), p, **kw)
    lvlh = simulate_nonlinear(make_controller(PAPER_CASES[5], p, position_frame="lvlh"), p, **kw)
    assert np.linalg.norm(head.x[-1, 0:2]) < 1e-3
    assert np.linalg.norm(lvlh.x[-1, 0:2]) > 0.03


def test_continuous_yaw_counter_torque_is_stable(p):
    """With J_r the continuous-time closed loop stays stable (the algebraic loop
    through Eq 16 is solved exactly), unlike the sampled one (test_flight)."""
    q = p.replace(J_r=3.357e-5)
    r = simulate_nonlinear(make_controller((), q), q, t_end_s=5.0, rtol=1e-8, atol=1e-10, n_points=6)
    assert np.abs(r.x[-1]).max() < 0.05


def test_reproduce_writes_figures(tmp_path, capsys):
    assert reproduce_main(["--out", str(tmp_path), "--duration", "2"]) == 0
    names = sorted(f.name for f in tmp_path.iterdir())
    assert len(names) == 9 and all(n.endswith(".png") for n in names)
    assert all((tmp_path / n).stat().st_size > 10_000 for n in names)
    assert "case3_nonlinear" in capsys.readouterr().out


def test_reproduce_bad_out(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    assert reproduce_main(["--out", str(f)]) == 2
    assert "not a folder" in capsys.readouterr().err


@pytest.mark.parametrize("period_s,one_step", [(1e-3, True), (0.5, False)])
def test_a_held_period_is_solve_ivps_dop853_bit_for_bit(p, monkeypatch, period_s, one_step):
    """A held control period of the EOM (A1-A12, Case 3's trim wrench held from the Section 5.1 offset) is what
    ``solve_ivp(method="DOP853", first_step=period)`` returns, bit for bit: 1 ms is one step of the whole period,
    taken with scipy's tableau and error norm without solve_ivp; 0.5 s is too long for one step at rtol 1e-12
    (the error norm rejects it): then solve_ivp itself integrates the period, in the steps it chooses."""
    from scipy.integrate import solve_ivp

    from hexfail_mj.analysis import simulate
    from hexfail_mj.analysis.dynamics import eom

    c = make_controller(PAPER_CASES[3], p, setpoint=(0, 0, -2.0, 0))
    x0 = PAPER_X0 + np.r_[c.setpoint[:3], 0, 0, c.setpoint[3], np.zeros(6)]
    u = p.mixer() @ c.trim.omega_sq

    def fun(_t, x):
        return eom(x, u, p, 0.0, 0.0)

    calls = []
    monkeypatch.setattr(simulate, "solve_ivp", lambda *a, **k: calls.append(a) or solve_ivp(*a, **k))
    t0, t1 = 2.0, 2.0 + period_s
    held = simulate._held_period(fun, t0, t1, x0, 1e-12, 1e-13)
    ref = solve_ivp(fun, (t0, t1), x0, method="DOP853", rtol=1e-12, atol=1e-13, first_step=t1 - t0)
    np.testing.assert_array_equal(held, ref.y[:, -1])
    assert len(calls) == (not one_step) and (len(ref.t) == 2) == one_step  # ref.t: t0 and the end of each step


def test_the_eom_command_has_one_compiled_signature(p):
    """``rotor_command`` hands the compiled controller contiguous arrays: a record's row (a row of a transposed
    solution, strided) gets the signature ``make install`` precompiled, not a second one compiled on a user's
    first ``reproduce`` (the rows' commands of every EOM record are computed so)."""
    from hexfail_mj.core.paper_controller import paper_command, paper_tables, rotor_command

    c = make_controller(PAPER_CASES[3], p)
    tab = paper_tables([c])
    strided = np.zeros((12, 3)).T[1]
    assert not strided.flags.c_contiguous
    np.testing.assert_array_equal(rotor_command(tab, 0, strided), rotor_command(tab, 0, np.zeros(12)))
    assert {sig[2].layout for sig in paper_command.signatures} == {"C"}
