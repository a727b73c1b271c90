"""The flight loop's straight-line control law against the controller's matrix form (Figure 4)."""

import numpy as np
import pytest

from hexfail_mj.analysis.controller import make_controller, straight_line_command
from hexfail_mj.analysis.layout import PPNNPN


def _check(c, p, rng, scale):
    law = straight_line_command(c, p.b)
    for _ in range(50):
        x = rng.normal(scale=scale, size=12)
        dx = c.state_error(x)  # what the flight loop passes: heading-frame position, wrapped psi
        ctrl = np.full(c.omega_r_bar.size, np.nan)
        wr = np.array(law(ctrl, *dx.tolist()))
        # Omega_r = trim + R_a M (-K dx), the one-matrix form G = R_a M (-K)
        np.testing.assert_allclose(wr, c.omega_r_bar + c.G @ dx, rtol=1e-12, atol=1e-11)
        # thrust = b Omega^2 with Omega = clip(Omega_r, 0, sqrt(Omega_max))^2 (Controller.rotor_speeds)
        np.testing.assert_allclose(ctrl, p.b * c.rotor_speeds(x) ** 2, rtol=1e-12, atol=1e-11)


@pytest.mark.parametrize("failed", [(), (3,), (0, 2), (1, 4), (0, 2, 4), (1, 4, 5), (0, 1, 2, 3)])
def test_straight_line_law_equals_matrix_law(p, failed):
    """Small errors (linear range) and large ones (both clip limits reached)."""
    c = make_controller(failed, p, best_effort=True)
    rng = np.random.default_rng(len(failed))
    _check(c, p, rng, 0.05)
    _check(c, p, rng, 3.0)


def test_straight_line_law_other_layout_and_dense_gain(p):
    """A dense gain (no zero pattern to exploit) and the PPNNPN layout give the same law."""
    rng = np.random.default_rng(7)
    K = rng.normal(size=(4, 12))
    c = make_controller((2,), p, layout=PPNNPN, K=K)
    _check(c, p, rng, 0.2)
    assert straight_line_command(c, p.b).source.count(" * e") == 48  # nothing dropped


def test_round_off_coefficients_dropped(p):
    """The healthy LQR gain's Riccati round-off (|K_ij| ~ 1e-14 where the hover
    model's decoupling gives 0) is not evaluated: 12 of 48 entries remain."""
    c = make_controller((), p)
    src = straight_line_command(c, p.b).source
    assert sum(line.count(" * e") for line in src.splitlines() if line.lstrip().startswith("u")) == 12


def test_failed_rotor_commands_zero(p):
    c = make_controller((0, 2, 4), p)
    ctrl = np.full(6, np.nan)
    wr = straight_line_command(c, p.b)(ctrl, *np.full(12, 0.3).tolist())
    assert [wr[i] for i in (0, 2, 4)] == [0.0, 0.0, 0.0]
    assert [ctrl[i] for i in (0, 2, 4)] == [0.0, 0.0, 0.0]
