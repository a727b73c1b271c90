"""The fly CLI: summary, JSON shape, logs and plots, and every bad input."""

import json
import os

import numpy as np
import pytest

from hexfail_mj.fly import main


def test_json_summary(capsys):
    assert main(["--fail", "1,3,5", "--duration", "4", "--no-video", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["failed"] == [1, 3, 5] and out["classification"] == "yaw_spinning"
    assert out["verdict"] == "yaw_sacrificed" and out["video"] is None
    assert set(out["metrics"]) >= {
        "max_position_error_m",
        "final_position_error_m",
        "max_tilt_deg",
        "final_yaw_rate_rad_s",
        "peak_rotor_speed_rad_s",
        "saturated_s",
    }


def test_healthy_text_summary(capsys):
    assert main(["--duration", "3", "--no-video"]) == 0
    out = capsys.readouterr().out
    assert "failed motors   : none" in out and "recovered" in out


def test_lost_case_is_not_an_error(capsys):
    assert main(["--fail", "1,2,3", "--duration", "4", "--no-video", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["verdict"] == "lost" and out["classification"] == "uncontrollable"


def test_log_and_plot(tmp_path, capsys):
    npz, csv, png = tmp_path / "r.npz", tmp_path / "r.csv", tmp_path / "r.png"
    assert main(["--fail", "1", "--duration", "3", "--no-video", "--log", str(npz), "--plot", str(png)]) == 0
    assert main(["--fail", "1", "--duration", "3", "--no-video", "--log", str(csv)]) == 0
    z = np.load(npz)
    assert z["x"].shape == (3001, 12) and list(z["failed"]) == [1]
    header = csv.read_text().splitlines()[0].split(",")
    assert header[0] == "t_s" and "omega6_rad_s" in header
    assert png.stat().st_size > 20_000
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.csv", "r.npz", "r.png"]


@pytest.mark.parametrize(
    "argv,msg",
    [
        (["--fail", "0"], "--fail '0': motor 0 does not exist (motors are 1-6)"),
        (["--fail", "1,,3"], "--fail '1,,3': empty motor number between commas"),
        (["--fail", "1,1"], "--fail '1,1': motor 1 given twice"),
        (["--fail", "7"], "--fail '7': motor 7 does not exist (motors are 1-6)"),
        (["--fail", "a"], "--fail 'a': 'a' is not a motor number (1-6)"),
        (["--fail", "1", "--fail", "3"], "--fail given 2 times: list every motor in one --fail, e.g. --fail 1,3"),
        (["--no-video", "--video", "a.mp4"], "--video and --no-video contradict each other: give one"),
        (["--at", "-1"], "--at -1: must be a finite number >= 0"),
        (["--duration", "-5"], "--duration -5: must be a finite number > 0"),
        (["--duration", "0"], "--duration 0: must be a finite number > 0"),
        (["--detect-delay", "-0.1"], "--detect-delay -0.1: must be a finite number >= 0"),
        (["--fail", "1", "--at", "12"], "--at 12: the kill must lie within the flight: 0 <= --at <= 9.998 s"),
        (["--rate", "300"], "--rate 300: must divide the physics rate 1000 Hz"),
        (["--rate", "250"], "--rate 250: the sampled loop of the paper's LQR is unstable at this rate"),
        # found by test_fuzz: a positive rate so slow that its period overflowed the sampled-loop analysis
        (["--rate", "1.1754943508222875e-38"], "--rate 1.17549e-38: must be >= 0.2 Hz: two control periods within"),
        (["--rate", "1e-5", "--duration", "1e6", "--max-record-mb", "1e9", "--lqr", "actuator"],
         "--rate 1e-05: the actuator-aware LQR has no design at this rate: no sampled design at 1e-05 Hz"),
        (["--rotor-inertia", "3e-5"], "--rotor-inertia 3e-05: a rotor inertia needs a motor lag --motor-tau > 0"),
        (["--motor-tau", "1e-300"], "--motor-tau 1e-300: must be 0 (instant motors) or >= the step 0.001 s"),
        (["--altitude", "0.21"], "--altitude 0.21: must be above 0.256 m"),
        (["--altitude", "0"], "--altitude 0: must be above 0.256 m"),
        (["--altitude", "-1"], "--altitude -1: must be above 0.256 m"),
        (["--altitude", "1e300"], "--altitude 1e+300: must be at most 10000 m"),
        (["--at", "nan", "--fail", "1"], "--at nan: the kill must lie within the flight"),
        (["--motor-tau", "-0.01"], "--motor-tau -0.01: must be a finite number >= 0"),
        (["--px4-airmode", "1"], "--px4-airmode 1 is PX4's MC_AIRMODE: it applies to --controller px4 only"),
        (["--rotor-inertia", "inf"], "--rotor-inertia inf: must be a finite number >= 0"),
        (["--record-rate", "300"], "--record-rate 300: must divide the control rate 1000 Hz"),
        (["--duration", "1e6", "--max-record-mb", "100"], "--duration 1e+06: the record would need"),
        (["--max-record-mb", "0"], "--max-record-mb 0: must be a finite number > 0"),
        (["--video", "/nonexistent-dir/x.mp4"], "folder '/nonexistent-dir' does not exist"),
        (["--video", "out.avi"], "--video 'out.avi': must end in .mp4"),
        (["--log", "out.txt", "--no-video"], "--log 'out.txt': must end in .npz or .csv"),
        (["--width", "5"], "--width and --height must be between 16 and 4096 pixels"),
        (["--fps", "0"], "--fps 0: must be between 1 and 240 frames per second"),
        (["--frobnicate"], "unrecognized arguments"),
        (["--log", "/proc/run.npz"], "--log '/proc/run.npz': folder '/proc' is not writable"),  # root passes access()
        (["--log", "ok.npz", "--plot", "/proc/run.png"], "--plot '/proc/run.png': folder '/proc' is not writable"),
        (["--video", "/proc/x.mp4"], "--video '/proc/x.mp4': folder '/proc' is not writable"),
        (["--wind", "-3,0"], "--wind '-3,0': expected three numbers"),  # a negative list is a value, not an option
        # a given --at is where the metrics start, for a healthy flight too: one after the end cannot apply
        (["--at", "20", "--duration", "10"], "--at 20: must lie within the flight (--duration 10): 0 <= --at <= 9.998"),
        (["--at", "9.999", "--no-video"], "--at 9.999: must lie within the flight (--duration 10): 0 <= --at <= 9.998"),
        (["--fail", "1@3", "--at", "20", "--no-video"], "--at 20: must lie within the flight (--duration 10)"),
    ],
)
def test_bad_input_one_line_exit_2_nothing_written(tmp_path, capsys, argv, msg):
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        assert main(argv) == 2
    finally:
        os.chdir(cwd)
    err = capsys.readouterr().err
    assert msg in err, err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []  # not even the default videos/ folder


def test_unwritable_video_folder(tmp_path, capsys):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        if os.access(ro, os.W_OK):  # root ignores permission bits: use a file as the "folder"
            target = tmp_path / "file"
            target.write_text("")
            path = str(target / "x.mp4")
        else:
            path = str(ro / "x.mp4")
        assert main(["--video", path, "--duration", "1", "--at", "0.5"]) == 2
        err = capsys.readouterr().err
        assert "--video" in err and ("not writable" in err or "not a folder" in err)
    finally:
        ro.chmod(0o700)


def test_six_failed_is_fine_but_hopeless(capsys):
    assert main(["--fail", "1,2,3,4,5,6", "--duration", "3", "--no-video", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["verdict"] == "lost"


def test_healthy_flight_is_measured_from_at(tmp_path, capsys):
    """--at is also where a healthy flight's metrics start: the reference state is the record's at 3 s, and the
    maximum tilt is that after 3 s (the Section 5.1 offset's 4 deg at the start is not counted)."""
    npz = tmp_path / "r.npz"
    assert main(["--at", "3", "--duration", "5", "--no-video", "--json", "--log", str(npz)]) == 0
    m = json.loads(capsys.readouterr().out)["metrics"]
    z = np.load(npz)
    t, x, sp = z["t_s"], z["x"], np.array([0.0, 0.0, -2.0])
    after = t >= 3.0 - 1e-9
    assert np.linalg.norm(x[after][0, 0:3] - sp) == pytest.approx(m["kill_position_error_m"], rel=1e-12)
    tilt = np.degrees(np.arccos(np.cos(x[:, 3]) * np.cos(x[:, 4])))
    assert m["max_tilt_deg"] == pytest.approx(tilt[after].max(), rel=1e-9) and tilt.max() > 3 * m["max_tilt_deg"]
    assert m["tail_s"] == pytest.approx(0.25 * 2.0, abs=2e-3)  # the tail is a quarter of the 2 s measured


def test_short_healthy_flight_is_not_refused(capsys):
    """The default kill time (2 s) does not apply to a healthy 1 s flight: nothing names --at."""
    assert main(["--duration", "1", "--no-video", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["verdict"] == "recovered" and out["horizon_s"] == 1.0


def test_verdict_has_a_horizon_and_says_when_the_spin_still_grows(capsys):
    """Case 5 without yaw damping: yaw-sacrificed over the 6 s flown, the yaw rate still growing
    (the residual torque -0.090 N m of Eq 29 accelerates yaw at a constant rate); the healthy
    vehicle's does not grow."""
    assert main(["--fail", "1,3,5", "--duration", "6", "--no-video", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["verdict"] == "yaw_sacrificed" and out["horizon_s"] == 6.0 and out["yaw_rate_growing"] is True
    assert out["metrics"]["max_position_error_m"] < 0.01  # README: position held to < 1 cm
    assert main(["--duration", "6", "--no-video", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["yaw_rate_growing"] is False


def test_motor_tau_and_rotor_inertia_reach_the_flight(capsys):
    """--motor-tau and --rotor-inertia set the airframe: a 50 ms motor lag raises the tilt after motor 1 fails."""
    assert main(["--fail", "1", "--duration", "4", "--no-video", "--json"]) == 0
    fast = json.loads(capsys.readouterr().out)["metrics"]["max_tilt_deg"]
    argv = ["--fail", "1", "--duration", "4", "--no-video", "--json", "--motor-tau", "0.05", "--rotor-inertia", "3e-5"]
    assert main(argv) == 0
    assert json.loads(capsys.readouterr().out)["metrics"]["max_tilt_deg"] > fast


# The first run with an empty numba cache says it compiles and the next says nothing: asserted by
# tests/test_bench.py::test_bench_quick_json_shape on the bench's own cold start (one cold compile for both).


def test_negative_wind_components_are_values(capsys):
    """--wind -3,0,0 (toward the south) parses as a value, as --wind=-3,0,0 does."""
    assert main(["--fail", "1", "--duration", "3", "--no-video", "--wind", "-3,0,0", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["wind_ned_m_s"] == [-3.0, 0.0, 0.0]


def test_ctrl_c_behind_a_clean_up_error_exits_130(capsys):
    """An error raised while Ctrl-C unwinds (a video writer closing its pipe) is still an interruption."""
    from hexfail_mj.cli import run

    def body():
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt:
            raise RuntimeError("Error writing video") from None  # no __cause__, but the context is Ctrl-C

    def chained():
        try:
            raise KeyboardInterrupt
        finally:
            raise RuntimeError("Error writing video")

    assert run("prog", chained) == 130
    assert capsys.readouterr().err == "prog: interrupted\n"
    with pytest.raises(RuntimeError):  # "from None" hides the context: a real error, not hidden
        run("prog", body)


def test_default_video_names_tell_the_failure_kinds_apart(tmp_path):
    """A partial, stuck or sequential spec gets its own default video name, not its motors' plain set's."""
    from hexfail_mj.fly import _parse

    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        names = {spec: _parse(["--fail", spec, "--duration", "8"])[2].name for spec in ("2", "2:0.6", "4:stuck",
                                                                                        "1,4", "1@2,4@5")}  # fmt: skip
    finally:
        os.chdir(cwd)
    assert names == {"2": "fail-2.mp4", "2:0.6": "fail-2_0.6.mp4", "4:stuck": "fail-4_stuck.mp4",
                     "1,4": "fail-1-4.mp4", "1@2,4@5": "fail-1at2-4at5.mp4"}  # fmt: skip


def test_detect_none_is_named_in_the_controller_line():
    """--detect none: the summary does not claim a re-trim that never happens (issue 19, item 9)."""
    from hexfail_mj.results.flight_report import controller_label
    from hexfail_mj.sim.flight import FlightConfig

    assert controller_label(FlightConfig(failed=(1,), detect="none")).startswith("paper, never told of a failure")
    assert controller_label(FlightConfig(failed=(1,))) == "paper (re-trim and allocation, Eq 38/40)"


def test_landing_is_measured_by_its_touchdown(capsys):
    """fly --land reports the landing by the landing (issue 19, item 8): the touchdown point against the point
    below the kill, its speed and tilt; not the hover's position errors against a setpoint that keeps
    descending (a good landing printed 'final position error 1.85 m')."""
    assert main(["--fail", "1,3,5", "--at", "0.5", "--land", "--land-after", "0.2", "--descent-rate", "1",
                 "--altitude", "1", "--no-video", "--json"]) == 0  # fmt: skip
    out = json.loads(capsys.readouterr().out)
    land = out["landing"]
    assert land["verdict"] == "landed" and 0 <= land["drift_from_kill_m"] < 0.2
    assert main(["--fail", "1,3,5", "--at", "0.5", "--land", "--land-after", "0.2", "--descent-rate", "1",
                 "--altitude", "1", "--no-video"]) == 0  # fmt: skip
    text = capsys.readouterr().out
    assert "m from the point below the kill" in text and "final position error" not in text


def test_default_video_names_tell_the_airframes_apart(tmp_path):
    """An airframe other than Table 1's puts its name in front of the default video name, so that
    ``make demo``'s octocopter and coaxial videos do not overwrite the paper's (or each other's); a file's
    name with characters a file name should not have is made safe."""
    from hexfail_mj.analysis.airframe_file import load_airframe, to_toml
    from hexfail_mj.fly import _parse

    odd = tmp_path / "odd.toml"
    odd.write_text(to_toml(load_airframe("quad-x").replace(name="my quad/v2")))
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        names = [
            _parse(argv + ["--duration", "8"])[2].name
            for argv in (
                ["--fail", "1,2"],
                ["--airframe", "paper", "--fail", "1,2"],
                ["--airframe", "octo-x", "--fail", "1,2"],
                ["--airframe", "coax-x8", "--fail", "1,6", "--profile", "realistic"],
                ["--layout", "PPNNPN", "--fail", "1"],
                ["--airframe", "hexa-x", "--fail", "2:0.6"],
                ["--airframe", str(odd), "--fail", "1"],
            )
        ]
    finally:
        os.chdir(cwd)
    assert names == ["fail-1-2.mp4", "fail-1-2.mp4", "octo-x-fail-1-2.mp4", "coax-x8-fail-1-6-realistic.mp4",
                     "paper-ppnnpn-fail-1.mp4", "hexa-x-fail-2_0.6.mp4", "my_quad_v2-fail-1.mp4"]  # fmt: skip


def test_default_video_names_tell_the_controllers_apart(tmp_path, monkeypatch):
    """fly --fail 1 --controller px4 wrote over the paper's videos/fail-1.mp4 (issue 19, item 9): a controller
    other than the paper's puts its name at the end of the default video name."""
    from hexfail_mj.fly import _parse

    monkeypatch.chdir(tmp_path)
    names = [_parse(["--fail", "1", "--duration", "4"] + extra)[2].name
             for extra in ([], ["--controller", "px4"], ["--controller", "none"])]  # fmt: skip
    assert names == ["fail-1.mp4", "fail-1-px4.mp4", "fail-1-none.mp4"]
