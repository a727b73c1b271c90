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
        (["--fail", "0"], "motor 0 does not exist"),
        (["--fail", "1,,3"], "empty motor number"),
        (["--fail", "1,1"], "motor 1 given twice"),
        (["--fail", "7"], "motor 7 does not exist"),
        (["--fail", "a"], "'a' is not a motor number"),
        (["--at", "-1"], "--at must be a finite number >= 0"),
        (["--duration", "-5"], "--duration must be"),
        (["--detect-delay", "-0.1"], "--detect-delay must be"),
        (["--at", "12"], "--at 12 s is beyond --duration 10 s"),
        (["--rate", "300"], "must divide the physics rate"),
        (["--at", "nan"], "--at must be a finite number"),
        (["--video", "/nonexistent-dir/x.mp4"], "does not exist"),
        (["--video", "out.avi"], "must end in .mp4"),
        (["--log", "out.txt", "--no-video"], "must end in .npz or .csv"),
        (["--width", "5"], "--width and --height"),
        (["--frobnicate"], "unrecognized arguments"),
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
    assert list(tmp_path.rglob("*.*")) == []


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
