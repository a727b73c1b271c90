"""Issue 22: a user's Python controller sees what a flight controller sees, is told what the detector
reports (every failure kind and detector), fails in one line, and flies fly, compare and the env."""

import json
from pathlib import Path

import numpy as np
import pytest

from hexfail_mj.analysis.airframe import PAPER
from hexfail_mj.compare import main as compare_main
from hexfail_mj.controllers import Report, load_controller
from hexfail_mj.env.hexfail import HexFailEnv
from hexfail_mj.fly import main as fly_main
from hexfail_mj.results.metrics import flight_metrics
from hexfail_mj.sim.flight import FlightConfig, fly
from hexfail_mj.sim.noise import DEFAULT

HERE = Path(__file__).parent
USER = HERE / "user_controller.py"
EXAMPLE = HERE.parent / "examples" / "pd_controller.py"
BASE = dict(at_s=0.3, duration_s=0.8)


def _user(name="make"):
    return f"{USER}:{name}"


#: The user module's call log (the module as load_controller imported it).
CALLS = load_controller(_user()).__globals__["CALLS"]


def _line(text: str) -> int:
    """The line of tests/user_controller.py where ``text`` first appears."""
    return next(i for i, line in enumerate(USER.read_text().splitlines(), 1) if text in line)


def _pair(**kw):
    """The compiled paper controller and the user's numpy paper law on the same flight."""
    CALLS["make"].clear()
    kw = {**BASE, **kw}
    ref = fly(FlightConfig(**kw))
    rec = fly(FlightConfig(controller=_user(), **kw))
    return ref, rec, list(CALLS["make"])


@pytest.fixture(scope="module")
def noisy():
    """Motor 1 lost under the default sensor noise, and the same flights without noise."""
    return _pair(failed=(1,), noise=DEFAULT), _pair(failed=(1,))


def test_user_controller_reads_the_estimate_under_noise(noisy):
    """Under --noise default the user's paper law gets the estimate, as the compiled paper law does: it
    flies that controller's flight to round-off (the same estimator, the same noise draws), which differs
    from the noise-free flight by the noise's effect (before the fix it got the true state and flew the
    noise-free flight exactly)."""
    (ref_n, rec_n, _), (ref_0, rec_0, _) = noisy
    np.testing.assert_allclose(rec_n.x, ref_n.x, atol=1e-9)
    np.testing.assert_allclose(rec_n.omega_cmd, ref_n.omega_cmd, rtol=1e-9, atol=1e-6)
    np.testing.assert_allclose(rec_0.x, ref_0.x, atol=1e-9)
    d_user, d_paper = np.abs(rec_n.x - rec_0.x).max(), np.abs(ref_n.x - ref_0.x).max()
    assert d_user > 1e-4 and d_user == pytest.approx(d_paper, rel=1e-6)
    assert rec_n.controller_input == "estimate" and rec_0.controller_input == "true state"
    assert ref_n.controller_input == "estimate"
    assert rec_n.clipped_commands == 0 and ref_n.clipped_commands is None and rec_n.controller_imu is False


def test_reports_of_the_oracle_total_loss(noisy):
    """make is called at t = 0 with the empty report, then once with the oracle's report of motor 1."""
    (_, rec, makes), _ = noisy
    assert makes == [(), (1,)]
    assert makes[0].t_s is None and isinstance(makes[0], Report)
    r = makes[1]
    assert r.effectiveness == (0.0,) and r.kinds == ("total",) and r.t_s == pytest.approx(0.3)
    assert [e[1] for e in rec.events] == ["kill", "switch"]


@pytest.mark.parametrize(
    "kw, reports",
    [
        (dict(failures="2:0.5"), [((2,), (0.5,), ("partial",), 0.3)]),
        (dict(failures="4:stuck", detect="oracle:0.02"), [((4,), (1.0,), ("stuck",), 0.32)]),
        (dict(failures="1@0.3,4@0.5"), [((1,), (0.0,), ("total",), 0.3), ((1, 4), (0.0, 0.0), ("total",) * 2, 0.5)]),
        (dict(failed=(1,), detect="none"), []),
    ],
)
def test_every_failure_kind_is_reported_and_flies_the_paper_law(kw, reports):
    """Partial, stuck and sequential failures fly with a user controller (refused before the fix): it is
    told, cumulatively, which motors, their estimated eta, kinds and the time; the user's paper law of
    those reports flies the compiled paper controller's flight (its re-plans) to round-off."""
    ref, rec, makes = _pair(**kw)
    assert makes[0] == () and [(tuple(r), r.effectiveness, r.kinds, r.t_s) for r in makes[1:]] == [
        (m, e, k, pytest.approx(t)) for m, e, k, t in reports
    ]
    np.testing.assert_allclose(rec.x, ref.x, atol=1e-8)
    assert rec.detections == ref.detections
    if "stuck" in str(kw):
        assert makes[1].held_rad_s[0] == pytest.approx(rec.omega[rec.t_s.searchsorted(0.31), 3], rel=1e-9)


def test_residual_detector_reports_to_the_user():
    """--detect residual (refused before the fix): the detector's finding, and only it, reaches make, when
    the detector finds it; the user's paper law of that report flies the compiled one's flight."""
    ref, rec, makes = _pair(failed=(1,), detect="residual")
    assert [tuple(r) for r in makes] == [(), (1,)]
    assert makes[1].kinds == ("total",) and 0.3 < makes[1].t_s < 0.4
    assert rec.detections == ref.detections and rec.detections[0]["t_s"] == makes[1].t_s
    np.testing.assert_allclose(rec.x, ref.x, atol=1e-8)


def test_imu_is_given_on_request():
    """A command with a parameter imu gets the IMU sample: gyro = the body rates, specific force
    ~ (0, 0, -g) in the hover (FRD), noise-free without --noise; the JSON says so."""
    CALLS["imu"].clear()
    rec = fly(FlightConfig(controller=_user("with_imu"), at_s=0.3, duration_s=0.3))
    imu = np.array(CALLS["imu"])
    assert rec.controller_imu is True and imu.shape == (301, 6)
    np.testing.assert_allclose(imu[:, :3], rec.x[:, 9:12], atol=1e-12)
    assert np.abs(imu[50:, 5] + 9.81).max() < 0.5 and np.abs(imu[50:, :2]).max() < 1.0


def test_clipped_commands_are_counted(capsys):
    """Two rotors out of range every control step: 2 x 301 clipped commands, in the record and fly's JSON."""
    assert fly_main(["--controller", _user("negative"), "--no-video", "--json", "--duration", "0.3"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["clipped_commands"] == 2 * 301
    assert out["controller_input"] == "true state" and out["controller_imu"] is False and out["detect"] == "oracle"


@pytest.mark.parametrize(
    "name, message, mark",
    [
        ("not_a_function", "make returned 42 (int), expected a function command(x, setpoint, t_s) at t = 0 s "
                           "(tests/user_controller.py:{})", "def not_a_function"),
        ("wrong_signature", "make returned command(x), which cannot be called as command(x, setpoint, t_s[, imu]) "
                            "at t = 0 s (tests/user_controller.py:{})", "    def command(x):"),
        ("raising_make", "make raised at t = 0 s (tests/user_controller.py:{}): RuntimeError: no gains for this "
                         "airframe", "raise RuntimeError"),
        ("raising", "command raised at t = 0.25 s (tests/user_controller.py:{}): KeyError: 'gain'", '{}["gain"]'),
        ("nan_after", "command returned nan for motor 3, expected 6 finite rotor speeds [rad/s] at t = 0.1 s "
                      "(tests/user_controller.py:{})", "def nan_after"),
        ("broken", "command returned an array of shape (3,), expected 6 rotor speeds [rad/s] (shape (6,)) at t = 0 s "
                   "(tests/user_controller.py:{})", "np.zeros(3)"),
    ],
)
def test_user_errors_are_one_line_and_nothing_is_written(name, message, mark, capsys, tmp_path, monkeypatch):
    """Exceptions and bad returns from make or command: one line naming the user's file and line, the
    flight time and the exception; exit 2 from fly and compare; no video, plot or JSON written."""
    monkeypatch.chdir(HERE.parent)
    spec = f"tests/user_controller.py:{name}"
    message = message.format(_line(mark) + (1 if name == "nan_after" else 0))  # its command's def
    video = tmp_path / "v.mp4"
    assert fly_main(["--controller", spec, "--video", str(video), "--json", "--duration", "0.4"]) == 2
    captured = capsys.readouterr()
    assert captured.err == f"python -m hexfail_mj.fly: error: --controller {spec!r}: {message}\n"
    assert captured.out == "" and list(tmp_path.iterdir()) == []
    out = tmp_path / "cmp"
    argv = ["--controllers", f"paper,{spec}", "--out", str(out), "--json", "--duration", "0.4", "--no-video"]
    assert compare_main(argv) == 2
    captured = capsys.readouterr()
    assert captured.err == f"python -m hexfail_mj.compare: error: --controllers {spec!r}: {message}\n"
    assert captured.out == "" and not any(out.iterdir())


def test_the_module_is_imported_once(tmp_path, capsys):
    """The user's module-level code runs once per process, however many times it is named."""
    src = tmp_path / "counted.py"
    src.write_text(
        "from pathlib import Path\nimport numpy as np\n"
        "p = Path(__file__).with_suffix('.count')\np.write_text(p.read_text() + 'x' if p.exists() else 'x')\n"
        "def make(failed, airframe):\n    return lambda x, sp, t: np.full(airframe.n_rotors, 400.0)\n"
        "other = make\n"
    )
    assert fly_main(["--controller", f"{src}:make", "--no-video", "--duration", "0.05"]) == 0
    assert load_controller(f"{src}:other") is load_controller(f"{src}:make")
    assert (tmp_path / "counted.count").read_text() == "x"
    capsys.readouterr()


def test_none_flies_partial_failures_without_learning():
    """controller none flies a partial failure and the residual detector's flight, told of nothing."""
    rec = fly(FlightConfig(controller="none", failures="2:0.5", detect="residual", **BASE))
    assert rec.detections == () and [e[1] for e in rec.events] == ["kill"]


@pytest.fixture(scope="module")
def example_flight():
    return fly(FlightConfig(controller=f"{EXAMPLE}:make", failed=(1,), at_s=0.5, duration_s=2.0))


def test_example_holds_a_total_loss(example_flight, capsys):
    """examples/pd_controller.py (cascaded PD, pseudo-inverse mixer without the reported motor, yaw let go
    where the rest cannot hover holding it) holds its point after motor 1 dies; fly's CLI flies it."""
    m = flight_metrics(example_flight)
    assert example_flight.end_reason == "duration" and m["final_position_error_m"] < 0.1 and m["max_tilt_deg"] < 10
    assert example_flight.clipped_commands == 0
    argv = ["--controller", f"{EXAMPLE}:make", "--fail", "1", "--at", "0.5", "--duration", "2", "--no-video", "--json"]
    assert fly_main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["metrics"]["final_position_error_m"] == pytest.approx(m["final_position_error_m"], rel=1e-9)


def test_example_through_compare(example_flight, tmp_path, capsys):
    argv = ["--fail", "1", "--at", "0.5", "--duration", "2", "--controllers", f"paper,{EXAMPLE}:make", "--out",
            str(tmp_path), "--no-video", "--json"]  # fmt: skip
    assert compare_main(argv) == 0
    doc = json.loads(capsys.readouterr().out)
    mine = doc["controllers"][1]
    assert mine["end_reason"] == "duration" and mine["controller_input"] == "true state"
    ref = flight_metrics(example_flight)["final_position_error_m"]
    assert mine["metrics"]["final_position_error_m"] == pytest.approx(ref, rel=1e-9)


def test_example_through_the_env_with_a_partial_failure_and_the_residual_detector(example_flight):
    """The env (every failure kind and detector, refused before the fix): the example, fed the env's info
    (state, setpoint, report), flies the flight fly flies with it; the observation's failure part is what
    the detector reported (1 - eta). A total loss: the same as fly's."""
    spec = f"{EXAMPLE}:make"
    make = load_controller(spec)
    for fail, kw in (("1", {}), ("2:0.5", dict(detect="residual"))):
        env = HexFailEnv(fail=fail, at_s=0.5, duration_s=2.0, **kw)
        obs, info = env.reset(seed=0)
        told, command = info["report"], make(info["report"], PAPER)
        while True:
            if info["report"] is not told:
                told, command = info["report"], make(info["report"], PAPER)
            omega = command(info["x"], info["setpoint"], info["t_s"])
            obs, reward, terminated, truncated, info = env.step((omega / PAPER.omega_max) ** 2)
            if terminated or truncated:
                break
        ref = fly(FlightConfig(controller=spec, at_s=0.5, duration_s=2.0, **({"failed": (1,)} if fail == "1" else
                                                                         {"failures": fail}), **kw))  # fmt: skip
        np.testing.assert_allclose(env.record().x, ref.x, atol=1e-9)
        assert env.record().detections == ref.detections
        if fail == "1":
            np.testing.assert_allclose(ref.x, example_flight.x, atol=1e-12)
            assert obs[12:].tolist() == [1, 0, 0, 0, 0, 0]
        else:
            eta = ref.detections[0]["effectiveness"][0] if ref.detections else 1.0
            assert obs[13] == pytest.approx(1.0 - eta)


def test_env_errors_are_worded_for_the_api():
    with pytest.raises(ValueError, match=r"^fail='1,9': motor 9 does not exist \(motors are 1-6\)$"):
        HexFailEnv(fail="1,9")
    with pytest.raises(ValueError, match=r"^fail='2:1.5': "):
        HexFailEnv(fail="2:1.5")


@pytest.mark.parametrize("fail, noise", [("1", DEFAULT), ("2:0.4", None)])
def test_paper_law_with_the_residual_detector_under_noise_and_for_a_partial_failure(fail, noise):
    """The residual detector's reports: motor 1 lost under --noise default (found from the noisy IMU; a
    partial loss is not found under this noise within the flight), motor 2 at 40 % without noise. The
    user's paper law, given the estimate and those reports, flies the compiled paper controller's flight to
    round-off, and is told what the detector found (for the partial loss its estimated eta, not the true 0.4)."""
    ref, rec, makes = _pair(failures=fail, detect="residual", noise=noise, duration_s=1.0)
    np.testing.assert_allclose(rec.x, ref.x, atol=1e-8)
    assert len(rec.detections) == len(ref.detections) == 1 and len(makes) == 2
    mine, theirs = rec.detections[0], ref.detections[0]
    assert {k: v for k, v in mine.items() if k != "effectiveness"} == {k: v for k, v in theirs.items()
                                                                       if k != "effectiveness"}  # fmt: skip
    np.testing.assert_allclose(mine["effectiveness"], theirs["effectiveness"], rtol=1e-12)
    found = rec.detections[0]
    assert makes[1] == tuple(found["motors"]) == (int(fail[0]),)
    assert makes[1].effectiveness == tuple(found["effectiveness"]) and makes[1].t_s == found["t_s"] > 0.3
    if noise is None:
        assert makes[1].kinds == ("partial",) and makes[1].effectiveness[0] != 0.4
        assert makes[1].effectiveness[0] == pytest.approx(0.4, abs=0.1)
    else:
        assert makes[1].kinds == ("total",) and rec.controller_input == "estimate"


def test_report_is_a_tuple_of_motor_numbers_with_the_estimates():
    """A Report compares, iterates and tests membership as the tuple of motor numbers that make used to get;
    its estimates travel with it, through pickling too (a campaign's worker processes)."""
    import pickle

    r = Report((2, 4), (0.5, 1.0), ("partial", "stuck"), 1.25, (None, 812.0))
    assert r == (2, 4) and 4 in r and len(r) == 2 and tuple(m - 1 for m in r) == (1, 3)
    back = pickle.loads(pickle.dumps(r))
    assert (back, back.effectiveness, back.kinds, back.t_s, back.held_rad_s) == (
        (2, 4), (0.5, 1.0), ("partial", "stuck"), 1.25, (None, 812.0))
    assert Report() == () and Report().t_s is None and Report((1,)).kinds == ("total",)
    with pytest.raises(ValueError, match="kinds are total, partial, stuck"):
        Report((1,), (0.5,), ("weak",))
