"""What the plots show: one quantity scale per axis, dead motors dashed, events marked, legends off the data."""

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")

from hexfail_mj.analysis.simulate import EOMRecord  # noqa: E402
from hexfail_mj.reproduce import caption  # noqa: E402
from hexfail_mj.sim.flight import FlightConfig, fly  # noqa: E402
from hexfail_mj.viz.plots import eom_figure, flight_figure  # noqa: E402


@pytest.fixture(scope="module")
def rec():
    """Case 5 with a detection delay, so that the kill and the controller switch are apart."""
    return fly(FlightConfig(failed=(1, 3, 5), at_s=1.0, detect_delay_s=0.3, duration_s=4.0))


@pytest.fixture(scope="module")
def fig(rec):
    import matplotlib.pyplot as plt

    f = flight_figure(rec, "yaw_sacrificed")
    f.canvas.draw()
    yield f
    plt.close(f)


def data_lines(ax):
    """The axis's plotted series (event markers excluded)."""
    return [ln for ln in ax.get_lines() if ln.get_gid() is None]


def axis(fig, label):
    (ax,) = [a for a in fig.axes if label in a.get_ylabel()]
    return ax


def test_flight_axes(fig, rec):
    """Roll/pitch in degrees, the heading error with the band the verdict calls held (issue 19, item 11: the
    verdict is about heading, and no axis showed it), yaw rate alone, position error about the setpoint,
    rotor speeds; one time axis."""
    from hexfail_mj.results.metrics import HEADING_HELD

    assert len(fig.axes) == 5 and len({ax.get_xlim() for ax in fig.axes}) == 1
    ax = axis(fig, "heading error")
    (head,) = data_lines(ax)
    expected = np.degrees((rec.x[:, 5] - rec.setpoint[3] + np.pi) % (2 * np.pi) - np.pi)
    shown = np.isfinite(head.get_ydata())
    assert np.allclose(head.get_ydata()[shown], expected[shown]) and shown.mean() > 0.95  # gaps only at wraps
    (band,) = ax.patches
    assert band.get_label() == "heading held (±3°)"
    span = (band.get_y(), band.get_y() + band.get_height())  # axhspan: data y, the whole width
    assert np.allclose(span, [-np.degrees(HEADING_HELD), np.degrees(HEADING_HELD)])
    att = data_lines(axis(fig, "attitude [deg]"))
    assert [ln.get_label() for ln in att] == ["roll φ", "pitch θ"]
    assert np.allclose(att[0].get_ydata(), np.degrees(rec.x[:, 3]))
    (yaw,) = data_lines(axis(fig, "yaw rate"))
    assert np.allclose(yaw.get_ydata(), rec.x[:, 11])
    lo, hi = axis(fig, "attitude [deg]").get_ylim()
    assert hi - lo < 10  # degrees of roll and pitch, not thousands of unwrapped yaw
    pos = data_lines(axis(fig, "position error"))
    assert [ln.get_label() for ln in pos] == ["x (north)", "y (east)", "z (down)"]
    for j, ln in enumerate(pos):
        assert np.allclose(ln.get_ydata(), rec.x[:, j] - rec.setpoint[j])


def test_dead_motors_dashed_from_the_kill(fig, rec):
    from hexfail_mj.viz.plots import ROTOR_COLOURS

    ax = axis(fig, "rotor speed")
    handles, labels = ax.get_legend_handles_labels()
    motors = [lb for lb in labels if lb.startswith("motor")]
    assert motors == ["motor 1 (failed)", "motor 2", "motor 3 (failed)", "motor 4", "motor 5 (failed)", "motor 6"]
    assert [h.get_linestyle() for h, lb in zip(handles, labels, strict=True) if "failed" in lb] == ["--"] * 3
    lines = [ln for ln in data_lines(ax) if len(ln.get_xdata())]
    for m in range(1, 7):
        mine = [ln for ln in lines if ln.get_color() == ROTOR_COLOURS[m - 1]]
        if m in (1, 3, 5):  # solid until the kill, dashed at 0 rad/s from it on
            before, after = mine
            assert before.get_linestyle() == "-" and before.get_xdata()[-1] == pytest.approx(1.0)
            assert after.get_linestyle() == "--" and after.get_xdata()[0] == pytest.approx(1.0)
            assert np.all(after.get_ydata() == 0.0)
        else:
            (only,) = mine
            assert only.get_linestyle() == "-" and np.array_equal(only.get_ydata(), rec.omega[:, m - 1])
    # equal speeds stay apart (issue 19, item 11: coinciding motors could not be told apart): each motor has
    # its own marker, at times of its own
    from hexfail_mj.viz.plots import ROTOR_MARKERS

    assert [h.get_marker() for h in handles if h.get_label().startswith("motor")] == list(ROTOR_MARKERS[:6])
    times = [frozenset(np.round(ln.get_xdata()[ln.get_markevery()[0] :: ln.get_markevery()[1]], 6)) for ln in lines]
    assert all(not (a & b) for j, a in enumerate(times) for b in times[j + 1 :])


def test_kill_and_switch_on_every_axis(fig):
    for ax in fig.axes:
        marks = {ln.get_gid(): ln.get_xdata()[0] for ln in ax.get_lines() if ln.get_gid()}
        assert marks == {"kill": pytest.approx(1.0), "switch": pytest.approx(1.3)}
    labels = fig.axes[0].get_legend_handles_labels()[1]
    assert "kill (motors 1,3,5)" in labels and "controller switch" in labels


def test_legends_do_not_cover_data(fig):
    for ax in fig.axes:
        legend = ax.get_legend().get_window_extent()
        assert legend.x0 >= ax.get_window_extent().x1


def test_early_end_marked():
    import matplotlib.pyplot as plt

    r = fly(FlightConfig(failed=(1, 2, 3), at_s=0.5, duration_s=3.0))
    f = flight_figure(r, "lost")
    gids = [ln.get_gid() for ln in f.axes[0].get_lines() if ln.get_gid()]
    assert gids == ["kill", "switch", "attitude_lost"]
    plt.close(f)


def spinning_eom(n=2001, t_end=10.0):
    """An EOM record shaped like Case 3 nonlinear: small phi, theta, psi running away, saw-tooth M_psi command."""
    t = np.linspace(0.0, t_end, n)
    x = np.zeros((n, 12))
    x[:, 3] = 0.05 * np.exp(-t) * np.cos(5 * t)
    x[:, 4] = -0.05 * np.exp(-t) * np.cos(5 * t)
    x[:, 11] = -4.0 * t
    x[:, 5] = -2.0 * t**2
    du_c = np.zeros((n, 4))
    du_c[:, 0] = 0.5 * np.exp(-t)
    du_c[:, 1] = 0.1 * np.exp(-t)
    du_c[:, 3] = 1.0 * 4.0 * t - 0.5 * np.remainder(x[:, 5] + np.pi, 2 * np.pi)
    du = du_c.copy()
    du[:, 3] = 0.0
    omega = np.tile([0.0, 560.0, 0.0, 400.0, 400.0, 400.0], (n, 1))
    return EOMRecord(t, x, du_c, du, omega, "nonlinear")


def test_eom_figure_keeps_scales_apart():
    """N and N m on separate axes; psi and r apart from phi, theta and p, q."""
    import matplotlib.pyplot as plt

    r = spinning_eom()
    f = eom_figure(r, "case3 nonlinear", caption(r), failed=(1, 3))
    labels = {ax.get_ylabel(): [ln.get_label() for ln in ax.get_lines()] for ax in f.axes}
    assert labels["ΔT [N]"] == ["ΔT commanded", "ΔT realised"]
    assert labels["ΔM_φ, ΔM_θ [N m]"] == ["ΔM_φ commanded", "ΔM_φ realised", "ΔM_θ commanded", "ΔM_θ realised"]
    assert labels["ΔM_ψ [N m]"] == ["ΔM_ψ commanded", "ΔM_ψ realised"]
    assert labels["roll, pitch [rad]"] == ["φ", "θ"]
    assert labels["yaw ψ [rad]"] == ["ψ"]
    assert labels["roll, pitch rates [rad/s]"] == ["p", "q"]
    assert labels["yaw rate r [rad/s]"] == ["r"]
    rot = [ln for ln in f.axes[-1].get_lines() if len(ln.get_xdata())]
    assert [ln.get_linestyle() for ln in rot] == ["--", "-", "--", "-", "-", "-"]
    # the rotor axis under the translation column, on its time axis and as wide (issue 19, item 11: a strip
    # across the three columns had a time axis of its own)
    f.canvas.draw()
    above = next(ax for ax in f.axes if ax.get_ylabel() == "ΔT [N]")
    box, top = f.axes[-1].get_position(), above.get_position()
    assert f.axes[-1].get_xlim() == above.get_xlim() and f.axes[-1].get_shared_x_axes().joined(f.axes[-1], above)
    assert (box.x0, box.x1) == pytest.approx((top.x0, top.x1), abs=1e-9)
    legend = f.axes[-1].get_legend().get_window_extent()
    assert legend.x0 >= f.axes[-1].get_window_extent().x1  # beside it, in the empty cell
    assert any("saw-tooth" in t.get_text() for t in f.texts)
    plt.close(f)


def test_caption_only_where_psi_runs_away():
    spinning = spinning_eom()
    text = caption(spinning)
    assert text is not None and "wrapped" in text and "realised ΔM_ψ stays within 0 N m" in text
    assert f"turns {np.abs(spinning.x[-1, 5]) / (2 * np.pi):.0f} times" in text
    calm = spinning_eom()
    calm.x[:, 5] = 0.1 * np.exp(-calm.t_s)
    assert caption(calm) is None


def test_every_rotor_of_an_octocopter_has_its_own_colour():
    """octo-x (8 rotors): eight legend entries, motors 1..8, in eight different colours (the six-colour cycle
    gave motors 7 and 8 the colours of 1 and 2); the failed ones dashed and labelled."""
    import matplotlib.pyplot as plt
    from matplotlib.colors import to_rgba

    rec = fly(FlightConfig(airframe="octo-x", failed=(1, 2), at_s=0.5, duration_s=1.0))
    f = flight_figure(rec, "recovered")
    try:
        handles, labels = axis(f, "rotor speed").get_legend_handles_labels()
        assert labels == ["motor 1 (failed)", "motor 2 (failed)"] + [f"motor {m}" for m in range(3, 9)]
        assert len({to_rgba(h.get_color()) for h in handles}) == 8
    finally:
        plt.close(f)


def test_campaign_plot_draws_zero_deviations_at_zero():
    """campaign.png drew zero deviations as 1e-6 on a log axis (issue 19, item 11): on its symmetric-log axis a
    zero deviation sits at zero."""
    import matplotlib.pyplot as plt

    from hexfail_mj.viz.campaign_plot import campaign_figure

    row = {"failed": (), "classification": "full", "recovered": 2, "yaw_sacrificed": 0, "lost": 0}
    ms = [{"max_position_error_m": 0.0, "max_tilt_deg": 1.0}, {"max_position_error_m": 0.0, "max_tilt_deg": 2.0}]
    fig = campaign_figure([row], [ms], "healthy")
    try:
        ax = fig.axes[1]
        assert ax.get_xscale() == "symlog"
        xs = np.concatenate([line.get_xdata() for line in ax.lines])
        assert xs.min() == 0.0 and xs.max() == 0.0  # the box, its whiskers and median all at zero
    finally:
        plt.close(fig)


def test_campaign_plot_title_names_the_conditions():
    """campaign.png's title says what the runs flew in (issue 19, item 11): vehicle, controller, landing, wind,
    turbulence, noise."""
    from hexfail_mj.results.campaign_report import plot_title
    from hexfail_mj.sim.campaign import CampaignConfig

    plain = plot_title(CampaignConfig(sets=((1,),), runs=5))
    assert plain.startswith("paper airframe, paper controller, 5 runs per set")  # "paper, paper" said neither
    assert "wind" not in plain and "landing" not in plain
    windy = plot_title(CampaignConfig(sets=((1,),), runs=5, airframe="octo-x", land=True, turbulence="light",
                                      wind_speed_range_m_s=(0.0, 8.0)))  # fmt: skip
    assert (
        windy.startswith("octo-x airframe, paper controller")
        and "landing at 0.5 m/s" in windy
        and "wind 0-8 m/s" in windy
    )
    assert "light turbulence" in windy


def test_wobble_figure_is_readable():
    """wobble_case*.png was a 1980x414 strip with tiny fonts and a ten-entry legend (issue 19, item 11): two
    rows of axes, 1300x820 pixels, every text at 10 pt or more, a legend of the rotor inertias (one colour each)
    and one of the models and marks, both outside the data; zero tilts drawn at zero."""
    import matplotlib.pyplot as plt

    from hexfail_mj.results.wobble import J_R_GRID, TAU_GRID, WobbleRun
    from hexfail_mj.viz.wobble_plot import DPI, wobble_figure

    runs, healthy, crit = [], {}, {}
    for J in J_R_GRID:
        for tau in TAU_GRID:
            healthy[(J, tau)] = not (J > 0 and tau < 0.02)
            crit[("case3", J, tau)] = 300.0 - 5e5 * J if tau > 0 else np.inf
            for model in ("mujoco", "eom"):
                tilt = 1e4 * J + 100 * tau
                runs.append(WobbleRun(model, "case3", J, tau, tilt, tilt / 2, -1e2 * J, -50.0 - 1e6 * J,
                                      3.0 if J == J_R_GRID[-1] and tau == TAU_GRID[-1] else None,
                                      model == "mujoco" and J > 0 and tau < 0.02))  # fmt: skip
    fig = wobble_figure({"runs": runs, "healthy_held": healthy, "critical_spin_rad_s": crit}, "case3", "case3")
    try:
        fig.canvas.draw()
        w, h = fig.get_size_inches() * DPI
        assert (round(w), round(h)) == (1300, 820)
        data = [ax for ax in fig.axes if ax.axison]
        assert len(data) == 5 and len({round(ax.get_position().y0, 3) for ax in data}) == 2  # two rows
        texts = [t for t in fig.findobj(matplotlib.text.Text) if t.get_text().strip() and t.get_visible()]
        assert min(t.get_fontsize() for t in texts) >= 10
        (legend_ax,) = [ax for ax in fig.axes if not ax.axison]
        legends = [a for a in legend_ax.get_children() if isinstance(a, matplotlib.legend.Legend)]
        assert sorted(len(lg.get_texts()) for lg in legends) == [4, len(J_R_GRID)]
        assert data[0].get_yscale() == "symlog" and data[0].get_ylim()[0] == 0.0
        zero = [ln for ln in data[0].get_lines() if len(ln.get_ydata()) and ln.get_ydata()[0] == 0.0]
        assert zero  # J_r = 0, no lag: a zero tilt at zero
    finally:
        plt.close(fig)
