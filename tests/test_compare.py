"""python -m hexfail_mj.compare: the same scenario flown by several controllers, table, plot, video, JSON."""

import json
from pathlib import Path

import numpy as np
import pytest

from hexfail_mj.compare import main

USER = Path(__file__).parent / "user_controller.py"


def test_compare_json_and_plot(tmp_path, capsys):
    """Case 1 (motor 1): the paper holds the position with yaw sacrificed; without management the vehicle
    is lost; PX4's pseudo-inverse uses motor 4, which the only yaw-balanced trim (Eq 24-29) must leave off,
    and its desaturation gives up roll and pitch: lost. A user's Python controller (the paper's law) gets
    the paper's verdict."""
    argv = ["--fail", "1", "--controllers", f"paper,px4,none,{USER}:make", "--duration", "6", "--at", "1"]
    assert main(argv + ["--no-video", "--json", "--out", str(tmp_path)]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["scenario"]["failed"] == [1] and doc["scenario"]["classification"] == "yaw_balanced"
    got = {c["name"]: c["verdict"] for c in doc["controllers"]}
    assert got == {"paper": "yaw_sacrificed", "px4": "lost", "none": "lost", f"{USER}:make": "yaw_sacrificed"}
    paper, user = doc["controllers"][0]["metrics"], doc["controllers"][3]["metrics"]
    assert user["max_position_error_m"] == pytest.approx(paper["max_position_error_m"], abs=1e-9)
    assert Path(doc["plot"]).is_file() and doc["video"] is None
    assert [e["event"] for e in doc["controllers"][2]["events"]][:1] == ["kill"]
    assert "switch" not in [e["event"] for e in doc["controllers"][2]["events"]]


def test_compare_video_grid(tmp_path, capsys):
    """One video, the flights side by side in step: width = 3 tiles, as many frames as the longest flight."""
    import mediapy

    argv = ["--fail", "1,3,5", "--duration", "1.5", "--at", "0.5", "--width", "160", "--height", "120"]
    assert main(argv + ["--fps", "10", "--out", str(tmp_path)]) == 0
    text = capsys.readouterr().out
    assert "paper" in text and "px4" in text and "none" in text
    video = tmp_path / "fail-1-3-5.mp4"
    frames = mediapy.read_video(video)
    assert frames.shape[1:] == (120, 480, 3)
    assert len(frames) >= 16  # 1.5 s at 10 fps, plus the held verdict frames
    assert not np.array_equal(frames[5][:, :160], frames[5][:, 320:])  # different flights in the tiles


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--controllers", "paper,paper"], "--controllers 'paper,paper': a controller given twice"),
        (["--controllers", "paper,,px4"], "--controllers 'paper,,px4': empty name between commas"),
        (["--controllers", "paper,pid"], "--controllers pid: must be one of paper, px4, none, indi or module:function"),
        (["--px4-airmode", "5"], "--px4-airmode 5: must be 0, 1 or 2"),
        (["--fail", "7"], "--fail '7': motor 7 does not exist (motors are 1-6)"),
    ],
)
def test_compare_bad_input(argv, message, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(argv + ["--out", str(out), "--no-video"]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert not out.exists()


def _documented_compare_rows():
    """The 'seven paper cases x the controllers' table of docs/findings/compare.md (the README's until it became
    a landing page): (failed, {column: verdict})."""
    text = (Path(__file__).parent.parent / "docs" / "findings" / "compare.md").read_text()
    head = "| Case | failed | class | `paper` | `px4` (MC_AIRMODE 0) | `px4` (MC_AIRMODE 1) | `none` |"
    lines = text[text.index(head) :].splitlines()[2:9]
    rows = []
    for line in lines:
        cells = [c.strip() for c in line.strip("|").split("|")]
        failed = tuple(int(i) for i in cells[1].split(","))
        verdicts = {}
        for key, cell in zip(("paper", "px4-0", "px4-1", "none"), cells[3:7], strict=True):
            word = cell.replace("*", "").split(":")[0].strip()
            verdicts[key] = verdicts["paper"] if word.startswith("as `paper`") else word
        rows.append((failed, verdicts))
    return rows


def test_documented_compare_table_is_what_the_controllers_fly():
    """Every verdict of the Compare table (docs/findings/compare.md; kill at 2 s, 10 s, defaults) is what compare
    flies."""
    from hexfail_mj.results.metrics import verdict
    from hexfail_mj.sim.flight import FlightConfig, fly

    rows = _documented_compare_rows()
    assert [r[0] for r in rows] == [(1,), (1, 4), (1, 3), (1, 2), (1, 3, 5), (1, 2, 4), (1, 2, 3)]
    flown = {"paper": ("paper", 0), "px4-0": ("px4", 0), "px4-1": ("px4", 1), "none": ("none", 0)}
    for failed, verdicts in rows:
        for key, expected in verdicts.items():
            name, airmode = flown[key]
            rec = fly(FlightConfig(failed=failed, controller=name, px4_airmode=airmode))
            assert verdict(rec) == expected, (failed, key)


def test_compare_figure_has_one_colour_per_controller():
    """Three overlay axes (position error, tilt, yaw rate), one line per controller in its colour and line
    style; then one rotor axis per controller, a colour per motor, dead motors dashed, on one time axis and one
    speed scale (issue 19, item 11: one rotor axis held 18 lines in 3 colours). A controller whose series
    repeats an earlier one's says so in the legend, and its line is dashed and narrower (identical lines hid
    each other: a controller seemed missing)."""
    from hexfail_mj.sim.flight import FlightConfig, fly
    from hexfail_mj.viz.compare_plot import CONTROLLER_COLOURS, CONTROLLER_STYLES, compare_figure
    from hexfail_mj.viz.plots import ROTOR_COLOURS

    recs = [fly(FlightConfig(failed=(1,), controller=c, duration_s=2.0, at_s=1.0)) for c in ("paper", "none")]
    names = ["paper", "none", "paper again"]
    fig = compare_figure(recs + recs[:1], names)
    axes = fig.axes
    assert [a.get_ylabel() for a in axes] == ["position error [m]", "tilt [deg]", "yaw rate r [rad/s]"] + [
        f"{n}:\nrotor speed\nΩ [rad/s]" for n in names
    ]
    assert len({a.get_xlim() for a in axes}) == 1 and len({a.get_ylim() for a in axes[3:]}) == 1
    for ax in axes[:3]:
        lines = [ln for ln in ax.get_lines() if ln.get_gid() != "kill"]
        assert [ln.get_color() for ln in lines] == list(CONTROLLER_COLOURS[:3])
        assert [ln.get_linestyle() for ln in lines] == ["-", "--", "-."] == list(CONTROLLER_STYLES[:3])
        assert lines[2].get_linewidth() < lines[0].get_linewidth()
        labels = ax.get_legend_handles_labels()[1]
        assert [lb for lb in labels if lb != "kill"] == ["paper", "none", "paper again (identical to paper)"]
    for ax in axes[3:]:
        rotor = [ln for ln in ax.get_lines() if len(ln.get_xdata()) and ln.get_gid() != "kill"]
        assert {ln.get_color() for ln in rotor} == set(ROTOR_COLOURS[:6])
        assert [ln.get_linestyle() for ln in rotor if ln.get_color() == ROTOR_COLOURS[0]] == ["-", "--"]
    motors = axes[3].get_legend_handles_labels()[1]
    assert motors[:2] == ["motor 1 (failed)", "motor 2"] and axes[4].get_legend() is None
    import matplotlib.pyplot as plt

    plt.close(fig)


def test_compare_names_its_outputs_by_airframe(tmp_path, capsys):
    """An airframe other than Table 1's puts its name in front of compare's output names (octo-x-fail-1.png),
    as fly's default video names do, so comparisons of two vehicles in one folder do not overwrite each other."""
    argv = ["--airframe", "octo-x", "--fail", "1", "--duration", "0.6", "--at", "0.3", "--no-video", "--json"]
    assert main(argv + ["--out", str(tmp_path)]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert Path(doc["plot"]).name == "octo-x-fail-1.png" and (tmp_path / "octo-x-fail-1.png").is_file()


def test_compare_table_says_n_a_and_fits_long_names():
    """A flight that ended before the kill has no metrics after it: "n/a", not zeros; a long controller name
    widens its column instead of breaking the table (issue 19, item 9)."""
    from types import SimpleNamespace

    from hexfail_mj.compare import _table

    m = {k: 0.0 for k in ("max_position_error_m", "final_position_error_m", "max_tilt_deg", "final_yaw_rate_rad_s",
                          "peak_rotor_speed_rad_s", "saturated_s")}  # fmt: skip
    at_2 = SimpleNamespace(reference_s=2.0)  # the kill
    early = SimpleNamespace(end_reason="ground_contact", t_s=np.array([0.0, 1.0]), config=at_2)
    late = SimpleNamespace(end_reason="duration", t_s=np.array([0.0, 4.0]), config=at_2)
    name = "tests/user_controller.py:make"
    lines = _table("scenario", ["px4", name], ["lost", "recovered"], [m, m], [early, late]).splitlines()
    assert lines[2].split()[-6:] == ["n/a"] * 6 and "0.0000" in lines[3]
    assert len({len(line) for line in lines[1:]}) == 1  # every row as wide as the header
