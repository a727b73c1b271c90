"""Property-based fuzz of every command line and input file (hypothesis): never a traceback.

Each CLI validates all of its input before it flies or writes anything (``_parse`` for fly, compare and
campaign; ``analyze``'s whole run is the analysis). Options are drawn from each parser's own grammar (its
argparse actions): numbers at and beyond their ranges, NaN and infinities, empty and repeated values, failure
specs, bad paths, and the airframe and noise files. The property: the parse returns, or raises the one-line
UsageError the CLI prints with exit 2, and leaves no file behind. A failing example found once becomes a plain
regression test in the CLI's own table of bad input (``fly --rate 1.1754943508222875e-38`` in ``test_fly_cli``).
"""

import json
import string
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hexfail_mj import analyze, campaign, compare, fly
from hexfail_mj.analysis.airframe import Airframe
from hexfail_mj.analysis.airframe_file import AirframeFileError, airframe_from_parameters, read_airframe
from hexfail_mj.cli import UsageError
from hexfail_mj.sim.noise import NoiseFileError, load_noise

SPECS = ["", "none", "all", "1", "1,3,5", "1@2:0.5,3@4", "2:stuck", "2:0.6", "7", "13", "1,1", "0", "-1", "1@",
         ":0.5", "1@2@3", "2:1.5", "2:stuck:0.5", "1,2,3,4,5,6", "a", "1,,2", "1@nan", "1@inf"]  # fmt: skip
WORDS = ["", "none", "default", "paper", "realistic", "octo-x", "coax-x8", "quad-x", "PPNNPN", "QQ", "px4",
         "module:function", "tests/user_controller.py:make", "light", "severe", "oracle", "oracle:0.02",
         "oracle:-1", "residual", "rk4", "lvlh", "fight"]  # fmt: skip
NUMBERS = st.one_of(
    st.sampled_from(["0", "-1", "1e-9", "1e9", "nan", "inf", "-inf", "0.5", "2", "1000", "333", "-3,0,0", "1,2",
                     "0.1,0.2", "1,2,3", ""]),  # fmt: skip
    st.integers(-(10**6), 10**6).map(str),
    st.floats(allow_nan=True, allow_infinity=True, width=32).map(repr),
)


def _value(action, folder: Path):
    """A value for one argparse action, from its own grammar and beyond it."""
    dest = action.dest
    paths = [str(folder / "out.mp4"), str(folder / "run.npz"), str(folder / "x.csv"), str(folder / "p.png"),
             str(folder), "/proc/nope.mp4", str(folder / "missing" / "deep" / "f.json"), "", "."]  # fmt: skip
    choices = [str(c) for c in (action.choices or ())]
    if dest in ("video", "log", "plot", "out"):
        return st.sampled_from(paths)
    if dest in ("fail",):
        return st.sampled_from(SPECS)
    if dest in ("airframe", "noise"):
        return st.sampled_from(["paper", "octo-x", "hexa-canted", "nope", str(folder / "af.toml"),
                                str(folder / "bad.params"), "/proc", "default", "none"])  # fmt: skip
    return st.one_of(st.sampled_from(choices or WORDS), NUMBERS)


def _argv(parser, folder: Path):
    """A command line: up to five of the parser's options, each with a drawn value (flags alone)."""
    actions = [a for a in parser._actions if a.option_strings and a.dest not in ("help", "viewer", "workers",
                                                                                 "scheduler")]  # fmt: skip

    @st.composite
    def draw(draw_):
        chosen = draw_(st.lists(st.sampled_from(actions), max_size=5))
        argv = []
        for a in chosen:
            flag = a.option_strings[-1]
            if a.nargs == 0:
                argv.append(flag)
            else:
                argv += [flag, draw_(_value(a, folder))]
        return argv

    return draw()


def _files(folder: Path) -> None:
    """Inputs that a drawn path may name: a good airframe, a bad .params, a noise file."""
    (folder / "af.toml").write_text('name = "x"\nCA_ROTOR_COUNT = 1\nCA_ROTOR0_PX = 0\nCA_ROTOR0_PY = 0\n')
    (folder / "bad.params").write_text("1\t1\tCA_ROTOR_COUNT\tfour\t6\n")


def _check(parse, argv, folder: Path) -> None:
    before = sorted(p.name for p in folder.iterdir())
    try:
        parse(argv)
    except UsageError as e:
        assert str(e) and "\n" not in str(e), (argv, str(e))
    after = sorted(p.name for p in folder.iterdir() if p.is_file())
    assert set(after) <= set(before), (argv, after)  # nothing written beside what was there


FUZZ = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@pytest.mark.parametrize("module", [fly, compare, campaign], ids=lambda m: m.__name__.split(".")[-1])
def test_command_lines_never_trace_back(module, monkeypatch):
    folder = Path(tempfile.mkdtemp())
    _files(folder)
    monkeypatch.chdir(folder)  # a default output folder (videos/, campaign/) lands here, never in the checkout

    @FUZZ
    @given(_argv(module.build_parser(), folder))
    def run(argv):
        _check(module._parse, argv, folder)

    run()


def test_analyze_never_traces_back(capsys):
    folder = Path(tempfile.mkdtemp())
    _files(folder)
    parser = analyze.build_parser()

    @settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
    @given(_argv(parser, folder).filter(lambda a: "--all" not in a and "--summary" not in a))
    def run(argv):
        assert analyze.main(argv) in (0, 2), argv
        err = capsys.readouterr().err
        assert "Traceback" not in err and err.count("\n") <= 1, (argv, err)

    run()


#: The characters of the drawn text: ASCII (the files' grammar: TOML's, JSON's and QGC's .params tokens,
#: quotes, brackets, separators), control characters, and multi-byte ones (accents, CJK, an emoji, zero-width
#: space, byte-order mark, NUL). An alphabet, not all of Unicode: hypothesis builds its table of every code
#: point (2.5 s) in each process that first draws unrestricted text, every suite worker of a fresh clone.
TEXT = string.printable + "\x00\x7f\x1bé߀中😀\u200b\ufeff\u2028"

KEYS = ["name", "description", "CA_ROTOR_COUNT", "CA_ROTOR0_PX", "CA_ROTOR0_PY", "CA_ROTOR0_PZ", "CA_ROTOR0_AX",
        "CA_ROTOR0_AZ", "CA_ROTOR0_CT", "CA_ROTOR0_KM", "CA_ROTOR1_PX", "CA_ROTOR1_PY", "CA_ROTOR1_CT",
        "CA_ROTOR1_KM", "CA_ROTOR2_PX", "CA_ROTOR3_KM", "CA_ROTOR17_PX", "SIH_MASS", "SIH_IXX", "SIH_IYY",
        "SIH_IZZ", "SIH_IXY", "SIH_T_TAU", "omega_max", "rotor_inertia", "yaw_damping", "gravity", "rotor_radius",
        "typo", "CA_ROTOR0_XX"]  # fmt: skip
VALUES = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-5, 20), st.booleans(),
                   st.text(TEXT, max_size=5), st.lists(st.integers(), max_size=2), st.none())  # fmt: skip


@settings(max_examples=300, deadline=None)
@given(st.dictionaries(st.sampled_from(KEYS), VALUES, max_size=20), st.booleans())
def test_airframe_reader_fuzz(values, qgc):
    """Random keys and values: an Airframe, or one line naming the problem; never another exception."""
    values = {k: v for k, v in values.items() if v is not None}
    try:
        af = airframe_from_parameters(values, source="fuzz.toml", name="fuzz", qgc=qgc)
    except AirframeFileError as e:
        assert "fuzz.toml" in str(e) and "\n" not in str(e)
    else:
        assert isinstance(af, Airframe) and af.n_rotors == values["CA_ROTOR_COUNT"]


@settings(max_examples=100, deadline=None)
@given(st.binary(max_size=200), st.sampled_from([".toml", ".params"]))
def test_airframe_file_bytes_fuzz(data, suffix):
    """Any bytes as an airframe file: read, or one AirframeFileError line."""
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / f"f{suffix}"
        path.write_bytes(data)
        try:
            read_airframe(path)
        except AirframeFileError as e:
            assert "\n" not in str(e)


@settings(max_examples=100, deadline=None)
@given(st.dictionaries(st.text(TEXT, max_size=25), st.one_of(st.floats(allow_nan=True), st.text(TEXT, max_size=4),
                                                        st.integers(), st.none()), max_size=6))  # fmt: skip
def test_noise_file_fuzz(doc):
    """Any JSON object as a noise file: a NoiseModel, or a NoiseFileError line."""
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "noise.json"
        path.write_text(json.dumps(doc))
        try:
            load_noise(str(path))
        except NoiseFileError as e:
            assert "\n" not in str(e)

