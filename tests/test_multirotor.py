"""Any multirotor: airframes in PX4's geometry, checked against PX4's own tests, MuJoCo and independent methods."""

import itertools
import json
import math
from pathlib import Path

import mujoco
import numpy as np
import pytest
from scipy.optimize import linprog

from hexfail_mj.analysis.acai import acai, attainable_wrench_set, hover_wrench
from hexfail_mj.analysis.airframe import PAPER, PAPER_PPNNPN, Airframe
from hexfail_mj.analysis.airframe_file import (
    AirframeFileError,
    airframe_from_parameters,
    load_airframe,
    read_airframe,
    shipped_airframes,
    to_toml,
)
from hexfail_mj.analysis.classification import failure_summary, symmetry_classes
from hexfail_mj.analysis.effectiveness import rotor_effectiveness
from hexfail_mj.analysis.trim import NoHoverTrimError, find_trim
from hexfail_mj.analyze import main as analyze_main
from hexfail_mj.sim.frames import P
from hexfail_mj.sim.model import load_model, model_dir, rotor_ids

PX4_TESTS = json.loads((Path(__file__).parent / "data" / "px4_effectiveness.json").read_text())["tests"]
AIRFRAMES = shipped_airframes()


def _px4_vehicle(case) -> dict:
    """A PX4 unit test's geometry as an airframe's parameters (a light body, so that it hovers)."""
    values = {"name": "px4-test", "CA_ROTOR_COUNT": len(case["positions"]), "omega_max": 1.0}
    for i, (p, a, ct, km) in enumerate(
        zip(case["positions"], case["axes"], case["thrust_coef"], case["moment_ratio"], strict=True)
    ):
        for s, v in zip(("PX", "PY", "PZ", "AX", "AY", "AZ"), (*p, *a), strict=True):
            values[f"CA_ROTOR{i}_{s}"] = float(v)
        values[f"CA_ROTOR{i}_CT"], values[f"CA_ROTOR{i}_KM"] = float(ct), float(km)
    values.update(SIH_MASS=0.05, SIH_IXX=1e-3, SIH_IYY=1e-3, SIH_IZZ=2e-3)
    return values


# --- PX4's effectiveness -----------------------------------------------------------------------------------


@pytest.mark.parametrize("case", PX4_TESTS, ids=lambda c: c["name"])
def test_effectiveness_equals_px4_unit_tests(case, tmp_path, capsys):
    """ActuatorEffectivenessRotorsTest's expected matrices (PX4's tolerance), from the bare function, from an
    airframe file, and from ``analyze --json``'s ``"effectiveness"``."""
    expected = np.array(case["expected"])
    B = rotor_effectiveness(case["positions"], case["thrust_coef"], case["moment_ratio"], case["axes"])
    np.testing.assert_allclose(B, expected, atol=case["tolerance"], rtol=0)
    af = airframe_from_parameters(_px4_vehicle(case))
    np.testing.assert_allclose(af.effectiveness(), expected, atol=case["tolerance"], rtol=0)
    path = tmp_path / "px4.toml"
    path.write_text(to_toml(af))
    assert analyze_main(["--airframe", str(path), "--fail", "1", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["airframe"] == {"name": "px4-test", "rotor_count": len(case["positions"])}
    np.testing.assert_allclose(out["effectiveness"], expected, atol=case["tolerance"], rtol=0)


# --- Table 1's vehicle as a file ----------------------------------------------------------------------------


def test_paper_files_are_table1_exactly():
    """airframes/paper.toml and paper-ppnnpn.toml load to the airframes built from Table 1 in code, field by
    field, so every analysis number and flight is today's; a file written back reads back equal."""
    assert load_airframe("paper") == PAPER and load_airframe("PNPNPN") == PAPER
    assert load_airframe("paper-ppnnpn") == PAPER_PPNNPN and load_airframe("PPNNPN") == PAPER_PPNNPN
    np.testing.assert_array_equal(PAPER.b, 2.98e-5)  # Table 1's b
    np.testing.assert_array_equal(PAPER.d, 1.140e-7)  # Table 1's d: |KM| b
    for af in (PAPER, PAPER_PPNNPN, load_airframe("hexa-canted"), load_airframe("coax-x8")):
        assert airframe_from_parameters(__import__("tomllib").loads(to_toml(af))) == af


def test_generated_mjcf_is_the_handwritten_model():
    """models/hexacopter.xml (hand-written, Table 1) and the MJCF generated from the paper airframe compile to
    the same physics: mass, inertia, rotor sites and gears, thrust limits, legs, gravity, timestep."""
    ref = mujoco.MjModel.from_xml_path(str(model_dir() / "scene.xml"))
    gen = load_model(PAPER)
    body_ref, body_gen = ref.body("hexacopter").id, gen.body("vehicle").id
    assert ref.body_mass[body_ref] == gen.body_mass[body_gen]
    assert ref.body_inertia[body_ref][2] == pytest.approx(PAPER.Ixx + PAPER.Iyy)  # what a compiler accepts
    np.testing.assert_array_equal(gen.body_inertia[body_gen], PAPER.inertia)  # Table 1's, written after
    for a, b in zip(rotor_ids(ref, 6), rotor_ids(gen, 6), strict=True):
        np.testing.assert_allclose(gen.site_pos[gen.actuator_trnid[b, 0]], ref.site_pos[ref.actuator_trnid[a, 0]],
                                   rtol=0, atol=1e-15)  # fmt: skip
        np.testing.assert_array_equal(gen.actuator_gear[b], ref.actuator_gear[a])
        np.testing.assert_allclose(gen.actuator_ctrlrange[b], ref.actuator_ctrlrange[a], rtol=1e-15)
    for leg in ("leg_front", "leg_left", "leg_right"):
        np.testing.assert_array_equal(gen.geom(leg).pos, ref.geom(leg).pos)
        np.testing.assert_array_equal(gen.geom(leg).size, ref.geom(leg).size)
    np.testing.assert_array_equal(gen.opt.gravity, [0, 0, -9.81])
    assert gen.opt.timestep == ref.opt.timestep and gen.nsensor == ref.nsensor == 3


def _model_wrench(model, n: int) -> np.ndarray:
    """The 6 x n wrench per newton of each actuator, read off the compiled model (site frames and gears), in
    PX4's rows and FRD: an independent route to the effectiveness divided by b_i."""
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    out = np.zeros((6, n))
    for i, act in enumerate(rotor_ids(model, n)):
        site = model.actuator_trnid[act, 0]
        z = model.site_quat[site]
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, z)
        axis = R.reshape(3, 3)[:, 2]  # the site's z axis in the body (FLU)
        gear = model.actuator_gear[act]
        force = gear[2] * axis
        torque = np.cross(model.site_pos[site], force) + gear[5] * axis
        out[:3, i], out[3:, i] = P @ torque, P @ force
    return out


@pytest.mark.parametrize("name", AIRFRAMES)
def test_every_airframe_compiles_to_its_effectiveness(name):
    """The generated MJCF of every shipped airframe loads, steps without warnings from its hover trim, has one
    actuator per rotor whose compiled site frame and gear give the airframe's effectiveness, and its body."""
    af = load_airframe(name)
    model = load_model(af)
    assert model.nu == af.n_rotors
    np.testing.assert_allclose(_model_wrench(model, af.n_rotors), af.wrench_matrix() / af.b, rtol=1e-12, atol=1e-12)
    body = model.body("vehicle").id
    assert model.body_mass[body] == af.m
    data = mujoco.MjData(model)
    data.qpos[2] = 2.0
    trim = find_trim((), af)
    data.ctrl[rotor_ids(model, af.n_rotors)] = af.b * trim.omega_sq
    for _ in range(100):
        mujoco.mj_step(model, data)
    assert data.warning.number.sum() == 0
    assert abs(data.qvel[2]) < 1e-9  # the trim holds: no vertical acceleration from the MJCF's thrusts


# --- symmetry ------------------------------------------------------------------------------------------------


def _brute_force_symmetries(af: Airframe) -> set:
    """Every rotor permutation that an orthogonal map keeping the vertical realises (Procrustes fit of the
    positions, then the axes compared), under which the 6 x n effectiveness maps onto itself: forces by R,
    roll and pitch moments by det(R) R, yaw by one sign; to the micrometre per metre of the airframe files
    (:data:`hexfail_mj.analysis.airframe.SYMMETRY_RTOL`). Every one of the n! permutations is tried, all at
    once as stacked arrays (the same tests, element by element, as one permutation at a time)."""
    P0, W = af.positions, af.wrench_matrix()
    tol, wtol = 1e-6 * np.abs(P0).max(), 1e-6 * np.abs(W).max()
    perms = np.array(list(itertools.permutations(range(af.n_rotors))))

    def close(a, b, atol):  # np.allclose(a, b, rtol=0, atol=atol) per permutation (axis 0)
        return np.all(np.abs(a - b) <= atol, axis=tuple(range(1, np.ndim(a))))

    Q = P0[perms]  # (n!, n, 3)
    U, _, Vt = np.linalg.svd(np.swapaxes(Q, 1, 2) @ P0)
    R = U @ Vt
    ok = close(P0 @ np.swapaxes(R, 1, 2), Q, tol) & close(R[:, :, 2], np.array([0, 0, 1]), 1e-6)
    ok &= close(af.axes @ np.swapaxes(R, 1, 2), af.axes[perms], 1e-6)
    Wp = np.swapaxes(W.T[perms], 1, 2)  # (n!, 6, n): W[:, perm]
    ok &= close(Wp[:, 3:], R @ W[3:], wtol)
    det = np.linalg.det(R)[:, None, None]
    rot = Wp[:, :2] - det * (R[:, :2, :2] @ W[:2])
    ok &= close(rot, 0.0, wtol) & (close(Wp[:, 2], W[2], wtol) | close(Wp[:, 2], -W[2], wtol))
    return {tuple(int(i) for i in perm) for perm in perms[ok]}


@pytest.mark.parametrize("name", [n for n in AIRFRAMES if load_airframe(n).n_rotors <= 8])
def test_symmetry_group_equals_brute_force(name):
    """The computed group (rotations and mirrors from the geometry) equals every permutation a
    vertical-preserving orthogonal map realises; equivalent failure sets share their analysis class."""
    af = load_airframe(name)
    assert {perm for perm, _ in af.images()} == _brute_force_symmetries(af)
    if name == "paper":
        assert len(af.images()) == 12  # the hexagon's dihedral group (Section 4)


# --- trims and the ACAI by independent methods ---------------------------------------------------------------


def _lp_feasible(A, b, upper, off) -> bool:
    """Does A t = b have a solution with 0 <= t <= upper and t_j = 0 for the rotors ``off``? (HiGHS)."""
    bounds = [(0.0, 0.0) if j in off else (0.0, upper[j]) for j in range(A.shape[1])]
    return linprog(np.zeros(A.shape[1]), A_eq=A, b_eq=b, bounds=bounds, method="highs").status == 0


@pytest.mark.parametrize("name", [n for n in AIRFRAMES if not n.startswith("paper")])
def test_trims_and_acai_signs_by_linear_programs(name):
    """Every 1- and 2-motor failure set of every new airframe: a hover trim exists (balanced, or yaw released)
    iff an LP of the same equations finds one, the trim it returns solves them within the speed limits (a
    tilted hover's net force m g), and
    the ACAI is >= 0 iff the hover wrench lies in the zonotope (an LP over the rotor commands)."""
    af = load_airframe(name)
    n, W, t_max = af.n_rotors, af.mixer(), af.omega_max**2
    G = hover_wrench(af)
    for k in (1, 2):
        for failed in itertools.combinations(range(n), k):
            released = _lp_feasible(W[:3], G[:3], np.full(n, t_max), failed)
            try:
                trim = find_trim(failed, af)
            except NoHoverTrimError:
                assert not released, (name, failed)
            else:
                assert released, (name, failed)
                rows = 4 if trim.yaw == "balanced" else 3
                f_lat = trim.lateral_force(af)
                want = G[:rows].copy()
                want[0] = math.sqrt(G[0] ** 2 - f_lat @ f_lat)  # a tilted hover: |F| = m g (trim.py)
                np.testing.assert_allclose(W[:rows] @ trim.omega_sq, want, atol=1e-6 * G[0])
                assert np.all(trim.omega_sq[list(failed)] == 0) and np.all(trim.omega_sq <= t_max * (1 + 1e-9))
            motors = [i + 1 for i in failed]
            Z = attainable_wrench_set(motors, af).generators
            inside = _lp_feasible(Z, G, np.ones(n), failed)
            rho = acai(motors, af)
            assert (rho >= -1e-9) == inside, (name, failed, rho)


def test_failure_classes_match_the_literature():
    """Single failures (analysis of every set, counted per symmetry class):
    - a flat hexacopter keeps no yaw after any single failure (the paper, Section 4.2; Du et al. 2015), under
      either spin layout of Table 1 or PX4's hexa-x / hexa-plus, though it still hovers (yaw-limited);
    - Du et al.'s PPNNPN keeps full control for four of the six single failures (2015, Table 3);
    - an octocopter keeps full control after any single failure (Achtelik et al. 2012; Marks et al. 2012);
    - a hexacopter with rotors tilted about their arms keeps it too (Giribet et al. 2016; Michieletto et al.
      2018), at the price of a lateral force;
    - a quadrotor has no hover trim of the paper's kind with one rotor lost: the trim switches the adjacent
      rotors off and W_k1 falls to rank 2 (Mueller & D'Andrea 2014 need the spinning body's dynamics, which
      the linearisation about a non-rotating hover does not have)."""
    for name in ("paper", "hexa-x", "hexa-plus"):
        assert failure_summary(load_airframe(name), (1,))[1] == {"full": 0, "yaw_limited": 6, "uncontrollable": 0,
                                                                 "sets": 6}  # fmt: skip
    assert failure_summary(PAPER_PPNNPN, (1,))[1]["full"] == 4
    assert failure_summary(load_airframe("octo-x"), (1,))[1]["full"] == 8
    assert failure_summary(load_airframe("hexa-canted"), (1,))[1]["full"] == 6
    assert failure_summary(load_airframe("quad-x"), (1,))[1]["uncontrollable"] == 4


def test_summary_counts_every_set_once():
    """The per-class summary equals analysing every set one by one (octo-x: 8 + 28 + 56 sets)."""
    from hexfail_mj.analysis.classification import YAW_LIMITED, analyze_set

    af = load_airframe("coax-x8")
    counted = failure_summary(af, (1, 2, 3))
    direct = {k: {"full": 0, "yaw_limited": 0, "uncontrollable": 0, "sets": 0} for k in (1, 2, 3)}
    for s in symmetry_classes(af):
        if 1 <= len(s) <= 3:
            c = analyze_set(s, af, subspace=False).classification
            direct[len(s)]["yaw_limited" if c in YAW_LIMITED else c] += 1
            direct[len(s)]["sets"] += 1
    assert counted == direct
    assert [direct[k]["sets"] for k in (1, 2, 3)] == [math.comb(8, k) for k in (1, 2, 3)]


# --- bad airframe files ---------------------------------------------------------------------------------------

GOOD = (Path(__file__).resolve().parents[1] / "hexfail_mj" / "airframes" / "quad-x.toml").read_text()


@pytest.mark.parametrize(
    "change,message",
    [
        ("CA_ROTOR9_PX = 0.1", "CA_ROTOR9_PX names rotor 9, but CA_ROTOR_COUNT = 4 (rotors 0..3)"),
        ("propeller = 3", "unknown key 'propeller'"),
        ('SIH_MASS = "heavy"', "SIH_MASS must be a number, got 'heavy'"),
        ("SIH_MASS = -1.0", "SIH_MASS = -1 must be > 0"),
        ("CA_ROTOR0_CT = 0.0", "CA_ROTOR0_CT = 0 N must be > 0"),
        ("CA_ROTOR1_AX = 0.0\nCA_ROTOR1_AY = 0.0\nCA_ROTOR1_AZ = 0.0", "the thrust axis of rotor 1"),
        ("SIH_IXY = 1.0", "is not positive definite"),
        ("CA_ROTOR_COUNT = 2.5", "CA_ROTOR_COUNT must be an integer"),
        ("SIH_MASS = 100.0", "cannot hover even healthy"),
        ("SIH_T_TAU = inf", "SIH_T_TAU must be finite"),
    ],
)
def test_bad_airframe_file_is_one_line(tmp_path, change, message):
    key = change.split("=")[0].strip()
    lines = [ln for ln in GOOD.splitlines() if not ln.startswith(key + " ") or key.startswith("CA_ROTOR9")]
    path = tmp_path / "bad.toml"
    path.write_text("\n".join(lines) + "\n" + change + "\n")
    with pytest.raises(AirframeFileError) as e:
        read_airframe(path)
    text = str(e.value)
    assert message in text and str(path) in text and "\n" not in text


def test_missing_keys_are_named_all_at_once(tmp_path):
    path = tmp_path / "few.toml"
    path.write_text('name = "few"\nCA_ROTOR_COUNT = 2\nCA_ROTOR0_PX = 0.1\n')
    with pytest.raises(AirframeFileError, match="missing CA_ROTOR0_PY, CA_ROTOR0_CT, CA_ROTOR0_KM, CA_ROTOR1_PX"):
        read_airframe(path)


def test_qgroundcontrol_params_export(tmp_path):
    """A QGC parameter export (tab-separated vehicle, component, name, value, type) reads as the same vehicle;
    parameters the tool does not use are ignored; missing ones are named."""
    af = load_airframe("quad-x")
    rows = ["# Onboard parameters for Vehicle 1", "#", "# Vehicle-Id Component-Id Name Value Type",
            "1\t1\tMC_ROLL_P\t6.5\t9", f"1\t1\tCA_ROTOR_COUNT\t{af.n_rotors}\t6"]  # fmt: skip
    for i in range(af.n_rotors):
        p, a = af.rotor_position[i], af.rotor_axis[i]
        for s, v in zip(("PX", "PY", "PZ", "AX", "AY", "AZ"), (*p, *a), strict=True):
            rows.append(f"1\t1\tCA_ROTOR{i}_{s}\t{v!r}\t9")
        rows.append(f"1\t1\tCA_ROTOR{i}_CT\t{float(af.ct[i])!r}\t9")
        rows.append(f"1\t1\tCA_ROTOR{i}_KM\t{float(af.km[i])!r}\t9")
    for key, v in (("SIH_MASS", af.m), ("SIH_IXX", af.Ixx), ("SIH_IYY", af.Iyy), ("SIH_IZZ", af.Izz),
                   ("SIH_IXY", af.Ixy), ("SIH_IXZ", af.Ixz), ("SIH_IYZ", af.Iyz), ("SIH_T_TAU", af.motor_tau_s)):
        rows.append(f"1\t1\t{key}\t{v!r}\t9")  # fmt: skip
    path = tmp_path / "iris.params"
    path.write_text("\n".join(rows) + "\n")
    got = load_airframe(str(path))
    assert got.name == "iris" and got.n_rotors == 4
    np.testing.assert_allclose(got.effectiveness(), af.effectiveness(), rtol=1e-12)  # the same CT, KM, geometry
    path.write_text("\n".join(r for r in rows if "SIH_MASS" not in r) + "\n")
    with pytest.raises(AirframeFileError, match="missing SIH_MASS"):
        load_airframe(str(path))


def test_unknown_airframe_name_lists_the_shipped_ones():
    with pytest.raises(AirframeFileError, match="airframe 'hexa-y': choose one of paper, paper-ppnnpn, .*quad-x"):
        load_airframe("hexa-y")


# --- flights ------------------------------------------------------------------------------------------------

CLASS_FLIGHTS = [
    ("octo-x", (), "full", "recovered"),
    ("octo-x", (1,), "full", "recovered"),
    ("octo-x", (1, 2, 7), "yaw_spinning", "yaw_sacrificed"),
    ("coax-x8", (1,), "full", "recovered"),
    ("coax-x8", (1, 5), "yaw_balanced", "yaw_sacrificed"),
    ("coax-x8", (1, 3, 5), "yaw_spinning", "yaw_sacrificed"),
    ("coax-x8", (1, 6), "uncontrollable", "lost"),  # a whole arm: both rotors of the front-right pair
    ("hexa-canted", (1,), "full", "recovered"),  # a tilted hover: 7.7 deg, the lateral force balanced
]


@pytest.mark.parametrize("name,failed,cls,expected", CLASS_FLIGHTS, ids=lambda v: str(v))
def test_a_flight_per_class_on_new_airframes(name, failed, cls, expected):
    """The paper's management on other airframes (paper profile, kill at 1 s, 5 s): each analysis class flies
    to its verdict, as Table 1's Cases do (full: recovered; yaw-limited: yaw sacrificed; uncontrollable: lost)."""
    from hexfail_mj.analysis.classification import analyze_set
    from hexfail_mj.analysis.profiles import profile
    from hexfail_mj.results.metrics import verdict
    from hexfail_mj.sim.flight import FlightConfig, fly

    af = profile("paper", load_airframe(name))
    if failed:
        assert analyze_set(failed, af, subspace=False).classification == cls
    rec = fly(FlightConfig(failed=failed, at_s=1.0, duration_s=5.0, airframe=af))
    assert verdict(rec) == expected, (name, failed, rec.end_reason)


def test_profiles_are_named_on_every_airframe():
    """The JSON names the profile of any airframe (the realistic hexa-x was labelled "custom"), and for a
    non-paper airframe lists what the options changed beyond its profile."""
    from hexfail_mj.analysis.profiles import profile
    from hexfail_mj.results.metrics import profile_json

    hexa = load_airframe("hexa-x")
    assert profile_json(profile("paper", hexa))["profile"] == "paper"
    real = profile("realistic", hexa)
    assert real.J_r == hexa.J_r > 0 and real.motor_tau_s == hexa.motor_tau_s > 0  # the file's own rotors
    assert profile_json(real) == {"airframe": {"name": "hexa-x", "rotor_count": 6}, "profile": "realistic",
                                  "params_differing_from_airframe": {}}  # fmt: skip
    custom = profile_json(real.replace(motor_tau_s=0.03))
    assert custom["profile"] == "custom" and custom["params_differing_from_airframe"]["motor_tau_s"] == 0.03
    assert profile_json(profile("realistic", PAPER))["params_differing_from_table1"] == {
        "J_r": 8.0e-5, "motor_tau_s": 0.026, "yaw_damping": 0.016}  # fmt: skip


@pytest.mark.parametrize("failed", [(1, 3, 5), (1,)])
def test_paper_flights_are_todays_to_round_off(failed):
    """Table 1's airframe flies as the hand-written models/hexacopter.xml flew (today's model, its inertia
    written after compiling as load_model did): the same flight to round-off through the generated MJCF."""
    from hexfail_mj.sim.flight import FlightConfig, fly

    ref = mujoco.MjModel.from_xml_path(str(model_dir() / "scene.xml"))
    ref.body_inertia[ref.body("hexacopter").id] = PAPER.inertia
    mujoco.mj_setConst(ref, mujoco.MjData(ref))
    cfg = FlightConfig(failed=failed, at_s=0.5, duration_s=2.0, airframe="paper")
    a, b = fly(cfg, model=ref), fly(cfg)
    assert a.end_reason == b.end_reason and len(a.t_s) == len(b.t_s)
    np.testing.assert_allclose(b.x, a.x, rtol=0, atol=1e-9)
    np.testing.assert_allclose(b.omega, a.omega, rtol=0, atol=1e-6)
