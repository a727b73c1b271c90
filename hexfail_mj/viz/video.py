"""Offscreen video of a flight record, streamed to ffmpeg frame by frame.

Frames are taken at simulation times k / fps from the record (see
:func:`video_timeline`). Each shows the vehicle from a camera that follows
it, as far away as the vehicle is large (:func:`camera_distance`), backing off
as it drifts so that the setpoint stays in view while it is near, and following
the vehicle when it is far (:func:`camera_framing`), with:

* the failed rotors red from the kill on;
* the setpoint (a magenta ball, a line down to the floor, and a line from
  the vehicle to it), so that a drifting vehicle does not look like a hover;
* a fading cyan trail of the last :data:`TRAIL_S` seconds of the path;
* a heading arrow (yellow) and behind it a fading fan over the angle the
  vehicle turned during the last frame interval, so that the sense and the
  speed of a spin read at any rate, even where the vehicle itself strobes;
* a HUD: time, failed motors, controller switch, position error about the
  setpoint (NED) and yaw rate, and at the top right a key to these aids
  (:func:`key_lines`); over the last :data:`VERDICT_S` seconds a
  verdict banner (the last frame is held when the flight ended too soon
  after the kill to show it that long).

The OpenGL context is opened here for the backend in ``MUJOCO_GL`` (which
``import hexfail_mj`` sets on a headless machine), not by mujoco's import, so
rendering works whichever of mujoco and hexfail_mj was imported first.
"""

from __future__ import annotations

import atexit
import dataclasses
import importlib
import math
import os
import sys
import threading
import time
from pathlib import Path

from . import backends

__all__ = [
    "ensure_gl",
    "GLUnavailableError",
    "render_video",
    "iter_frames",
    "frame_times",
    "video_timeline",
    "hud_text",
    "verdict_banner",
    "disc_colours",
    "scene_decorations",
    "camera_framing",
    "camera_distance",
    "key_lines",
    "Decoration",
    "VERDICT_S",
    "TRAIL_S",
]

#: How long the verdict is shown at the end of a video [s].
VERDICT_S = 2.0
#: Length of the fading trail [s].
TRAIL_S = 3.0
#: Trail samples per second of flight.
TRAIL_HZ = 10.0
#: Most triangles in the heading fan.
FAN_MAX_TRIANGLES = 24

SETPOINT_RGBA = (1.0, 0.0, 1.0, 0.9)
TRAIL_RGBA = (0.0, 0.9, 1.0, 0.9)
HEADING_RGBA = (1.0, 0.9, 0.0, 1.0)
FAILED_RGBA = (0.85, 0.0, 0.0, 0.95)
VERDICT_COLOURS = {"recovered": (90, 230, 90), "yaw_sacrificed": (255, 190, 40), "lost": (255, 70, 60),
                   "landed": (90, 230, 90), "hard_landing": (255, 190, 40), "crashed": (255, 70, 60)}  # fmt: skip

_GL_OFF = ("disable", "disabled", "off", "false", "0")


class GLUnavailableError(RuntimeError):
    """No offscreen OpenGL backend can be loaded."""


def ensure_gl() -> str:
    """Choose ``MUJOCO_GL`` if unset (see :mod:`hexfail_mj.viz.backends`) and check it can work.

    Returns
    -------
    str
        The backend :func:`render_video` will open: "osmesa", "egl", "cgl" (macOS) or "glfw".

    Raises
    ------
    GLUnavailableError
        With a one-line reason naming ``MUJOCO_GL`` and what to install.
    """
    backend = (backends.choose_gl_backend() or "glfw").lower().strip()
    if backend in _GL_OFF:
        raise GLUnavailableError(f"MUJOCO_GL={backend} turns rendering off: unset it or set MUJOCO_GL=osmesa")
    if backend == "osmesa" and not backends.has_library("OSMesa"):
        raise GLUnavailableError(
            "MUJOCO_GL=osmesa but libOSMesa is missing: apt-get install libosmesa6 (or set MUJOCO_GL=egl)"
        )
    if backend == "egl" and not backends.has_library("EGL"):
        raise GLUnavailableError("MUJOCO_GL=egl but libEGL is missing: apt-get install libegl1 (or MUJOCO_GL=osmesa)")
    if backend in ("osmesa", "egl", "cgl"):
        return backend
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise GLUnavailableError(
            f"MUJOCO_GL={backend or 'glfw'} needs a display, and DISPLAY is unset: set MUJOCO_GL=osmesa"
        )
    return "glfw"


def _open_gl_context(backend: str, width: int, height: int):
    """A current OpenGL context of ``backend``, whatever backend mujoco picked at its import."""
    try:
        cls = importlib.import_module(f"mujoco.{backend}").GLContext
        ctx = cls(width, height)
        ctx.make_current()
    except Exception as e:  # ImportError, RuntimeError, GLError: all mean "no context"
        msg = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise GLUnavailableError(f"MUJOCO_GL={backend}: cannot open an OpenGL context ({msg})") from None
    return ctx


#: The OpenGL context of each (process, thread, backend), kept between videos: a software context (OSMesa)
#: spends about a second on its first use (every video, and every tile of compare's grid, paid it again).
_GL_CONTEXTS: dict = {}


@atexit.register
def _free_gl_contexts() -> None:
    """Free the kept contexts while Python can still run their ``free`` (at interpreter shutdown, a
    context's own ``__del__`` prints an ignored ctypes error: OSMesa's handlers are gone by then)."""
    while _GL_CONTEXTS:
        _, ctx = _GL_CONTEXTS.popitem()
        try:
            ctx.free()
        except Exception:  # noqa: BLE001, S110 - a context of a thread or backend that is gone: nothing to free
            pass


def _current_gl_context(backend: str, width: int, height: int):
    """This thread's OpenGL context of ``backend``, made current (:func:`_open_gl_context` the first time)."""
    key = (os.getpid(), threading.get_ident(), backend)
    ctx = _GL_CONTEXTS.get(key)
    if ctx is None:
        ctx = _open_gl_context(backend, width, height)
        _GL_CONTEXTS[key] = ctx
    else:
        ctx.make_current()
    return ctx


# --------------------------------------------------------------------- timeline


def frame_times(duration_s: float, fps: float):
    """Simulation times of the video frames: 0, 1/fps, ... up to duration."""
    import numpy as np

    n = int(np.floor(duration_s * fps + 1e-9)) + 1
    return np.arange(n) / fps


def _event_time(rec, name: str) -> float | None:
    for t, n, _ in rec.events:
        if n == name:
            return float(t)
    return None


def _kill_time(rec) -> float | None:
    t = _event_time(rec, "kill")
    if t is None and rec.config.failed:
        t = float(rec.config.at_s)
    return t


def video_timeline(rec, fps: float, verdict_s: float = VERDICT_S):
    """Frame times and where the verdict shows.

    The verdict shows on the frames of the last ``verdict_s`` seconds of the
    flight, but never before the kill nor, for a landing, before the touchdown; when that leaves fewer than
    ``round(verdict_s * fps)`` frames (a flight that ended soon after the kill,
    or a short one), the flight's last instant is held until it has shown
    that many.

    Returns
    -------
    t : ndarray (F,)
        Simulation time of each frame [s] (the held frames all show the end, ``rec.t_s[-1]``).
    verdict : ndarray (F,) of bool
    """
    import numpy as np

    t_end = float(rec.t_s[-1])
    t = frame_times(t_end, fps)
    on = t > t_end - verdict_s + 1e-9
    kill = _kill_time(rec)
    if kill is not None:
        on &= t >= kill - 1e-9
    from ..core.landing import TD_T

    td = getattr(rec, "touchdown", None)
    if td is not None and np.isfinite(td[TD_T]):  # a landing: the verdict announces the touchdown, not before
        on &= t >= float(td[TD_T]) - 1e-9
    hold = max(0, int(round(verdict_s * fps)) - int(on.sum()))
    return np.concatenate([t, np.full(hold, t_end)]), np.concatenate([on, np.ones(hold, bool)])


# -------------------------------------------------------------------------- HUD


def _index(rec, t: float) -> int:
    import numpy as np

    return min(max(int(np.searchsorted(rec.t_s, t + 1e-9, side="right")) - 1, 0), len(rec.t_s) - 1)


def hud_text(rec, t: float) -> str:
    """The HUD at simulation time ``t``: time, failure, controller, position error, yaw rate.

    Motors are numbered 1..n; the position error is the position minus the
    setpoint [m], north, east and down; the yaw rate is the paper's body
    rate r [rad/s] (positive: clockwise seen from above).
    """
    i = _index(rec, t)
    x = rec.x[i]
    failed = ",".join(str(j) for j in rec.config.failed)
    kill = _kill_time(rec)
    fails = tuple(getattr(rec, "failures", ())) or rec.config.failure_list
    if any(f.kind != "total" or f.t_s != fails[0].t_s for f in fails) or rec.config.detect != "oracle":
        return _hud_general(rec, t, fails, x)
    if not failed:
        fail_line = "no motor failure"
    elif t + 1e-9 >= kill:
        fail_line = f"motor{'s' if len(rec.config.failed) > 1 else ''} {failed} dead since {kill:.2f} s"
    else:
        fail_line = f"motor{'s' if len(rec.config.failed) > 1 else ''} {failed} fail at {kill:.2f} s"
    switch = _event_time(rec, "switch")
    name = getattr(rec.config, "controller", "paper")
    label = "controller" if name == "paper" else f"controller {name.rsplit('/', 1)[-1]}"
    if switch is None:
        ctrl_line = f"{label}: healthy"
    elif t + 1e-9 >= switch:
        ctrl_line = f"{label}: switched at {switch:.2f} s"
    else:
        ctrl_line = f"{label}: healthy (switch at {switch:.2f} s)"
    sp = rec.setpoint_at(t)  # the hover, or a landing's descending setpoint
    e = [float(x[k] - sp[k]) for k in range(3)]
    r = float(x[11])
    sense = "" if abs(r) < 0.05 else (", clockwise" if r > 0 else ", anticlockwise")  # FRD: r > 0 turns nose right
    return "\n".join(
        [
            f"t = {t:5.2f} s",
            fail_line,
            ctrl_line,
            f"pos error {math.sqrt(sum(v * v for v in e)):6.3f} m  (N {e[0]:+.2f} E {e[1]:+.2f} D {e[2]:+.2f})",
            f"yaw rate {r:+7.2f} rad/s ({abs(r) / (2 * math.pi):.1f} rev/s{sense})",
        ]
        + _landing_hud(rec, t, i)
    )


def failed_by(rec, t: float) -> frozenset:
    """0-based rotors that have failed (any kind) by time t: drawn red."""
    fails = tuple(getattr(rec, "failures", ())) or rec.config.failure_list
    return frozenset(f.index for f in fails if t + 1e-9 >= f.t_s)


#: A working rotor that the trim (or the controller) holds at rest, drawn grey: not spinning [rad/s].
STOPPED_RAD_S = 1.0
STOPPED_RGBA = (0.45, 0.45, 0.45, 0.55)


def disc_colours(rec, t: float, i: int, spin_rgba) -> tuple:
    """Each rotor disc's colour at time t (record row i): red once dead or stuck; a partial motor between its
    spin colour and red by its lost share 1 - eta (60 % left: 40 % of the way to red); grey for a rotor at rest
    (a trim that switches it off, Case 1's motor 4); else its spin colour ``spin_rgba[k]``."""
    fails = {f.index: f for f in (tuple(getattr(rec, "failures", ())) or rec.config.failure_list) if t + 1e-9 >= f.t_s}
    out = []
    for k, base in enumerate(spin_rgba):
        f = fails.get(k)
        if f is not None and f.kind == "partial":
            eta = f.effectiveness
            out.append(tuple(eta * b + (1 - eta) * r for b, r in zip(base, FAILED_RGBA, strict=True)))
        elif f is not None:
            out.append(FAILED_RGBA)
        elif rec.omega[i, k] < STOPPED_RAD_S:
            out.append(STOPPED_RGBA)
        else:
            out.append(tuple(base))
    return tuple(out)


def _hud_general(rec, t: float, fails, x) -> str:
    """The HUD of partial, stuck or sequential failures, or of a detector other than the oracle: each
    failure as it happens, each detection as the controller makes it."""
    what = {"total": "dead", "stuck": "stuck"}
    done = [f for f in fails if t + 1e-9 >= f.t_s]
    if not fails:
        fail_line = "no motor failure"
    elif not done:
        fail_line = f"first failure at {fails[0].t_s:.2f} s"
    else:
        fail_line = "; ".join(
            f"m{f.motor} {what.get(f.kind, f'{100 * f.effectiveness:.0f}%')} {f.t_s:.2f} s" for f in done
        )
    seen = [d for d in getattr(rec, "detections", ()) if t + 1e-9 >= d["t_s"]]
    model = rec.config.detect
    if not seen:
        ctrl_line = "controller: healthy, never told" if model == "none" else f"controller: healthy ({model})"
    else:
        ctrl_line = "found: " + "; ".join(
            ",".join(f"m{m} {e:.2f}" for m, e in zip(d["motors"], d["effectiveness"], strict=True))
            + f" at {d['t_s']:.2f} s"
            for d in seen
        )
    e = [float(x[k] - rec.setpoint[k]) for k in range(3)]
    r = float(x[11])
    return "\n".join(
        [
            f"t = {t:5.2f} s",
            fail_line,
            ctrl_line,
            f"pos error {math.sqrt(sum(v * v for v in e)):6.3f} m  (N {e[0]:+.2f} E {e[1]:+.2f} D {e[2]:+.2f})",
            f"yaw rate {r:+7.2f} rad/s ({abs(r) / (2 * math.pi):.1f} rev/s)",
        ]
    )


def _landing_hud(rec, t: float, i: int) -> list[str]:
    """A landing flight's HUD line: descending (altitude, sink rate), or touched down."""
    cfg = rec.config
    if not cfg.land or t + 1e-9 < cfg.land_start_s:
        return []
    td = rec.touchdown
    if td is not None and math.isfinite(td[0]) and t + 1e-9 >= td[0]:
        return [f"touchdown at {td[0]:.2f} s: {td[1]:.2f} m/s down, tilt {td[2]:.1f} deg"]
    j = max(i - 1, 0)
    dt = float(rec.t_s[i] - rec.t_s[j]) or 1.0
    sink = float(rec.x[i, 2] - rec.x[j, 2]) / dt
    return [f"landing: altitude {-float(rec.x[i, 2]):.2f} m, sinking {sink:.2f} m/s"]


def verdict_banner(rec, verdict_text: str) -> str:
    """The verdict line: verdict, and why and when the flight ended if it ended early (a landing: its
    touchdown)."""
    td = getattr(rec, "touchdown", None)
    if td is not None and math.isfinite(td[0]) and rec.end_reason == "ground_contact":
        return f"verdict: {verdict_text} (touchdown at {td[0]:.2f} s, {td[1]:.2f} m/s)"
    if rec.end_reason and rec.end_reason != "duration":
        return f"verdict: {verdict_text} ({rec.end_reason.replace('_', ' ')} at {float(rec.t_s[-1]):.2f} s)"
    return f"verdict: {verdict_text}"


# ---------------------------------------------------------------- scene overlay


@dataclasses.dataclass(frozen=True)
class Decoration:
    """A visual aid added to the MuJoCo scene, in MuJoCo world coordinates (z up) [m].

    Attributes
    ----------
    kind : str
        "setpoint", "setpoint_drop", "error", "trail", "heading" or "fan".
    geom : str
        "sphere" (``points`` its centre, ``size`` its radius [m]), "line"
        (two points, ``size`` its width [px]), "arrow" (two points, ``size``
        its shaft radius [m]) or "triangle" (three points).
    points : tuple of (x, y, z) tuples
    size : float
    rgba : tuple of 4 floats
    """

    kind: str
    geom: str
    points: tuple
    size: float
    rgba: tuple


def _world(ned) -> tuple:
    """NED point (paper) to MuJoCo world (x north, y west, z up)."""
    return (float(ned[0]), -float(ned[1]), -float(ned[2]))


def _psi_unwrapped(rec):
    import numpy as np

    return np.unwrap(rec.x[:, 5])


#: Height of the heading arrow and fan above the body origin (the rotor discs are at 0.06 m) [m].
ARROW_LIFT_M = 0.1
ARROW_LENGTH_M = 0.85
FAN_RADIUS_M = 0.8
#: Largest angle of one fan triangle [rad].
FAN_STEP_RAD = math.radians(15)


def scene_decorations(rec, t: float, fps: float, trail_s: float = TRAIL_S, psi_unwrapped=None) -> list[Decoration]:
    """The setpoint marker, the trail, and the heading arrow and fan at simulation time ``t``.

    The fan spans the heading change over the last frame interval (at most
    one turn), from opaque at the arrow to faint: a motion blur that shows
    the sense and the speed of a spin however it aliases at the frame rate.

    Parameters
    ----------
    rec : FlightRecord
    t : float
        Simulation time [s].
    fps : float
        Frame rate [1/s].
    trail_s : float
        Trail length [s]; the trail's alpha fades linearly with age.
    psi_unwrapped : ndarray (N,), optional
        ``numpy.unwrap(rec.x[:, 5])``, to compute it once per video.
    """
    import numpy as np

    psi_u = _psi_unwrapped(rec) if psi_unwrapped is None else psi_unwrapped
    i = _index(rec, t)
    pos = tuple(float(v) for v in rec.qpos[i, :3])
    sp = _world(rec.setpoint_at(t)[:3])
    out = [
        Decoration("setpoint", "sphere", (sp,), 0.05, SETPOINT_RGBA),
        Decoration("setpoint_drop", "line", (sp, (sp[0], sp[1], 0.0)), 2.0, SETPOINT_RGBA[:3] + (0.5,)),
    ]
    if math.dist(pos, sp) > 0.02:
        out.append(Decoration("error", "line", (pos, sp), 2.0, SETPOINT_RGBA[:3] + (0.8,)))
    # trail: samples every 1/TRAIL_HZ back to trail_s ago; segments shorter than 2 mm are left out
    ages = np.arange(0.0, trail_s + 1e-9, 1.0 / TRAIL_HZ)
    ages = ages[t - ages >= float(rec.t_s[0]) - 1e-9]
    if len(ages) > 1:
        idx = np.clip(np.searchsorted(rec.t_s, t - ages + 1e-9, side="right") - 1, 0, len(rec.t_s) - 1)
        pts = rec.qpos[idx, :3].tolist()
        pts[0] = list(pos)
        k0 = 0
        for k in range(1, len(pts)):
            if math.dist(pts[k0], pts[k]) >= 0.002:
                a = TRAIL_RGBA[3] * (1.0 - ages[k0] / trail_s)
                seg = (tuple(pts[k0]), tuple(pts[k]))
                out.append(Decoration("trail", "line", seg, 3.0, TRAIL_RGBA[:3] + (a,)))
                k0 = k
    # heading: the nose direction in the horizontal plane, above the rotor discs
    centre = (pos[0], pos[1], pos[2] + ARROW_LIFT_M)

    def tip(psi, length):  # NED heading psi -> MuJoCo world (x north, y west)
        return (centre[0] + length * math.cos(psi), centre[1] - length * math.sin(psi), centre[2])

    psi_now = float(psi_u[i])
    out.append(Decoration("heading", "arrow", (centre, tip(psi_now, ARROW_LENGTH_M)), 0.012, HEADING_RGBA))
    swept = psi_now - float(psi_u[_index(rec, t - 1.0 / fps)])
    swept = max(-2 * math.pi, min(2 * math.pi, swept))
    n = min(FAN_MAX_TRIANGLES, math.ceil(abs(swept) / FAN_STEP_RAD))
    if abs(swept) > math.radians(3):
        for k in range(n):
            f0, f1 = k / n, (k + 1) / n
            a = 0.05 + 0.55 * (1.0 - f0)
            tri = (centre, tip(psi_now - f0 * swept, FAN_RADIUS_M), tip(psi_now - f1 * swept, FAN_RADIUS_M))
            out.append(Decoration("fan", "triangle", tri, 0.0, HEADING_RGBA[:3] + (a,)))
    return out


def _add_decorations(mujoco, scn, decorations) -> None:
    import numpy as np

    eye = np.eye(3).ravel()
    zero3 = np.zeros(3)
    types = {
        "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
        "line": mujoco.mjtGeom.mjGEOM_LINE,
        "arrow": mujoco.mjtGeom.mjGEOM_ARROW,
        "triangle": mujoco.mjtGeom.mjGEOM_TRIANGLE,
    }
    for d in decorations:
        if scn.ngeom >= scn.maxgeom:
            return
        g = scn.geoms[scn.ngeom]
        rgba = np.asarray(d.rgba, dtype=np.float32)
        kind = types[d.geom]
        if d.geom == "sphere":
            mujoco.mjv_initGeom(g, kind, np.full(3, d.size), np.asarray(d.points[0]), eye, rgba)
        elif d.geom == "triangle":
            # the triangle spans size[0] along the frame's x and size[1] along its y:
            # a (non-orthonormal) frame whose x and y point at the two far corners
            apex, p1, p2 = (np.asarray(p) for p in d.points)
            e1, e2 = p1 - apex, p2 - apex
            l1, l2 = float(np.linalg.norm(e1)), float(np.linalg.norm(e2))
            normal = np.cross(e1, e2)
            normal /= max(float(np.linalg.norm(normal)), 1e-12)
            mat = np.column_stack([e1 / l1, e2 / l2, normal]).ravel()
            mujoco.mjv_initGeom(g, kind, np.array([l1, l2, 0.0]), apex, mat, rgba)
        else:
            mujoco.mjv_initGeom(g, kind, zero3, zero3, eye, rgba)
            mujoco.mjv_connector(g, kind, d.size, np.asarray(d.points[0]), np.asarray(d.points[1]))
        g.category = mujoco.mjtCatBit.mjCAT_DECOR
        g.emission = 0.5
        scn.ngeom += 1


# ------------------------------------------------------------------------ frames

#: The view of the model's ``trackcom`` camera (behind the right of the vehicle, looking down).
CAMERA_AZIMUTH_DEG = 45.0
CAMERA_ELEVATION_DEG = -30.0
#: Camera distance of a hovering vehicle of Table 1's size (arm :data:`CAMERA_REFERENCE_ARM_M`) [m].
CAMERA_DISTANCE_M = 2.6
#: The arm the camera distance was tuned for: Table 1's l [m].
CAMERA_REFERENCE_ARM_M = 0.5
#: Closest the camera comes to a small airframe, so that the setpoint and the trail stay in the picture [m].
CAMERA_MIN_DISTANCE_M = 1.2
CAMERA_FOVY_DEG = 55.0


def camera_distance(airframe=None) -> float:
    """The hover camera distance for an airframe's size: :data:`CAMERA_DISTANCE_M` scaled by its arm
    (:attr:`~hexfail_mj.analysis.airframe.Airframe.arm`) over Table 1's 0.5 m, so that every vehicle fills
    the frame as Table 1's does, and at least :data:`CAMERA_MIN_DISTANCE_M` [m].

    Table 1's vehicle (and ``None``) gets 2.6 m exactly; the 0.28-m arms of ``octo-x`` and ``coax-x8``
    1.47 m, the 0.24-m arms of the hexa-x family 1.26 m.
    """
    if airframe is None:
        return CAMERA_DISTANCE_M
    scaled = CAMERA_DISTANCE_M * (airframe.arm / CAMERA_REFERENCE_ARM_M)
    return max(CAMERA_MIN_DISTANCE_M, scaled)


#: How far apart (in hover distances) the vehicle and the setpoint may be and both stay framed; beyond, the
#: camera follows the vehicle (the line to the setpoint shows where it is, the HUD how far).
CAMERA_FRAMED_SPAN = 0.8


def camera_framing(vehicle, setpoint, distance_m: float = CAMERA_DISTANCE_M) -> tuple[tuple, float]:
    """Camera target and distance that keep the vehicle large and central, and the setpoint in view while
    it is near.

    Parameters
    ----------
    vehicle, setpoint : 3 floats
        MuJoCo world positions [m].
    distance_m : float
        The distance at hover, over the setpoint (:func:`camera_distance` of the airframe) [m].

    Returns
    -------
    lookat : tuple of 3 floats
        Midway between them while they are at most F = ``CAMERA_FRAMED_SPAN * distance_m`` apart;
        farther (d > F), F^2 / (2 d) from the vehicle towards the setpoint: the camera returns to the
        vehicle as it goes away, so that it stays large and near the middle of the frame (a vehicle 8 m
        above its setpoint was a speck at the top edge, under the HUD).
    distance : float
        ``distance_m`` plus 1.1 times their distance d, or 1.1 F^2 / d beyond F [m].
    """
    v = [float(c) for c in vehicle]
    s = [float(c) for c in setpoint]
    apart, framed = math.dist(v, s), CAMERA_FRAMED_SPAN * distance_m
    span = apart if apart <= framed else framed * framed / apart  # farther: back to the vehicle, continuously
    w = 0.5 * span / apart if apart > 0 else 0.5
    return tuple(a + w * (b - a) for a, b in zip(v, s, strict=True)), distance_m + 1.1 * span


def iter_frames(
    rec,
    width: int = 640,
    height: int = 480,
    fps: float = 30.0,
    verdict_text: str | None = None,
    model=None,
    times=None,
):
    """Render the video's frames one by one.

    The frames are those of :func:`frame_times`, and, with a ``verdict_text``,
    those of :func:`video_timeline` (verdict banner, end held).

    Yields
    ------
    t : float
        Simulation time of the frame [s].
    frame : ndarray (height, width, 3) of uint8
        The frame, a view into a buffer that the next frame overwrites (copy it to keep it).

    The MuJoCo rendering context is freed when the generator is exhausted or closed; the OpenGL context
    under it is the thread's, kept for the next video (:func:`_current_gl_context`).
    ``model`` (from :func:`hexfail_mj.sim.model.load_model`) has its rotor
    colours changed while rendering and restored afterwards. ``times``: render
    only these simulation times (one frame of a live flight, e.g.).
    """
    backend = ensure_gl()
    import mujoco
    import numpy as np

    from ..sim.model import load_model

    model = model or load_model(rec.config.airframe)
    model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
    model.vis.global_.offheight = max(model.vis.global_.offheight, height)
    data = mujoco.MjData(model)
    n = rec.config.airframe.n_rotors
    disc_ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"disc{i + 1}") for i in range(n)]
    saved_matid = model.geom_matid[disc_ids].copy()
    saved_rgba = model.geom_rgba[disc_ids].copy()
    saved_fovy = float(model.vis.global_.fovy)
    sp_world = _world(rec.setpoint[:3])
    # spin colours from the flown airframe
    spin_mat = {1: model.mat("ccw").id, -1: model.mat("cw").id}
    normal_mat = [spin_mat[1 if s > 0 else -1] for s in rec.config.airframe.spin]
    spin_rgba = [tuple(float(v) for v in model.mat_rgba[m]) for m in normal_mat]
    if times is not None:
        t_frames = np.asarray(times, dtype=float)
        verdict_on = np.zeros(len(t_frames), bool)
    elif verdict_text:
        t_frames, verdict_on = video_timeline(rec, fps)
    else:
        t_frames = frame_times(float(rec.t_s[-1]), fps)
        verdict_on = np.zeros(len(t_frames), bool)
    psi_u = _psi_unwrapped(rec)
    hover_distance = camera_distance(rec.config.airframe)
    banner = verdict_banner(rec, verdict_text) if verdict_text else None
    banner_rgb = VERDICT_COLOURS.get(verdict_text or "", (255, 255, 255))

    _current_gl_context(backend, width, height)
    con = None
    try:
        con = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, con)
        scn = mujoco.MjvScene(model, maxgeom=model.ngeom + 200)
        # speed (DEVELOPERS.md): no shadows, reflections, haze or sky
        for flag in ("mjRND_SHADOW", "mjRND_REFLECTION", "mjRND_HAZE", "mjRND_SKYBOX"):
            scn.flags[getattr(mujoco.mjtRndFlag, flag)] = False
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.azimuth, cam.elevation = CAMERA_AZIMUTH_DEG, CAMERA_ELEVATION_DEG
        model.vis.global_.fovy = CAMERA_FOVY_DEG
        opt = mujoco.MjvOption()
        rect = mujoco.MjrRect(0, 0, width, height)
        raw = np.empty((height, width, 3), dtype=np.uint8)
        frame = raw[::-1]  # OpenGL rows run bottom-up: draw on, and hand out, the flipped view
        dead_shown = None
        for t, on in zip(t_frames.tolist(), verdict_on.tolist(), strict=True):
            i = _index(rec, t)
            data.qpos[:7] = rec.qpos[i]
            mujoco.mj_kinematics(model, data)
            mujoco.mj_camlight(model, data)
            sp_world = _world(rec.setpoint_at(t)[:3]) if rec.config.land else sp_world
            cam.lookat[:], cam.distance = camera_framing(rec.qpos[i, :3], sp_world, hover_distance)
            colours = disc_colours(rec, t, i, spin_rgba)
            if colours != dead_shown:
                for k, g in enumerate(disc_ids):
                    model.geom_matid[g] = -1
                    model.geom_rgba[g] = colours[k]
                dead_shown = colours
            mujoco.mjv_updateScene(model, data, opt, None, cam, mujoco.mjtCatBit.mjCAT_ALL, scn)
            _add_decorations(mujoco, scn, scene_decorations(rec, t, fps, psi_unwrapped=psi_u))
            mujoco.mjr_render(rect, scn, con)
            mujoco.mjr_readPixels(raw, None, rect, con)
            text = hud_text(rec, t)
            right = _overlay(frame, text)
            if text.strip():
                _key(frame, fps, right)
            if on and banner:
                _banner(frame, banner, banner_rgb)
            yield t, frame
    finally:
        if con is not None:
            con.free()
        model.geom_matid[disc_ids] = saved_matid
        model.geom_rgba[disc_ids] = saved_rgba
        model.vis.global_.fovy = saved_fovy


def render_video(
    rec,
    path: str | Path,
    width: int = 640,
    height: int = 480,
    fps: float = 30.0,
    verdict_text: str | None = None,
    model=None,
) -> dict[str, float]:
    """Write the record as an mp4, streaming each frame to the encoder as it is rendered.

    Memory does not grow with the video's length: one frame is held at a
    time. The file is written to a temporary name beside ``path`` and renamed
    when complete, so an interrupted render leaves no partial video.

    Edges are not anti-aliased by default (``offsamples="0"`` in scene.xml):
    on OSMesa's llvmpipe, 4x multisampling nearly doubles the rendering
    (a 10 s video at 640x480: 8.5 s instead of 4.7 s on two cores). For
    smooth edges at that cost, pass a ``model`` with
    ``model.vis.quality.offsamples = 4``.

    Returns
    -------
    dict
        ``render_s`` (wall time rendering, HUD included), ``encode_s`` (wall
        time waiting for the encoder, mostly its final flush; encoding
        otherwise runs beside the rendering) and ``frames``.
    """
    import mediapy  # pointed at an ffmpeg by ``import hexfail_mj`` (backends.ffmpeg_for_mediapy)

    path = Path(path)
    tmp = path.with_name(f".{path.stem}.tmp.{os.getpid()}{path.suffix}")
    n = 0
    t_render = t_encode = 0.0
    frames = iter_frames(rec, width, height, fps, verdict_text, model)
    try:
        t0 = time.perf_counter()
        item = next(frames, None)  # opens the OpenGL context: a GL error comes before ffmpeg starts
        with mediapy.VideoWriter(tmp, (height, width), fps=fps, ffmpeg_args=["-preset", "veryfast"]) as writer:
            while item is not None:
                t1 = time.perf_counter()
                writer.add_image(item[1])
                t2 = time.perf_counter()
                t_render += t1 - t0
                t_encode += t2 - t1
                n += 1
                t0 = t2
                item = next(frames, None)
            t1 = time.perf_counter()
            t_render += t1 - t0
        t_encode += time.perf_counter() - t1
        os.replace(tmp, path)
    finally:
        frames.close()
        if tmp.exists():
            tmp.unlink()
    return {"render_s": t_render, "encode_s": t_encode, "frames": n}


# ---------------------------------------------------------------------- drawing


def _overlay(img, text: str, x0: int = 8, y0: int = 8) -> int:
    """Draw the HUD text on a darkened box onto img (H, W, 3) in place; returns the box's right edge [px].

    Glyphs are rasterised once per size by Pillow (:class:`_Atlas`) and
    composed into lines with numpy (the lines that do not change are
    cached), so a frame's HUD costs a few array operations per line.
    """
    return _text_box(img, text, _Atlas.get(max(7, round(img.shape[0] / 32))), x0, y0, None)


def key_lines(fps: float) -> list[list[tuple[str, tuple]]]:
    """The key to the scene's aids (drawn top right, each part in its aid's colour): the heading arrow and
    its fan (the turn over the last frame interval, 1/fps); the setpoint, the trail and the red of a failed
    rotor. Lines of (text, rgb) parts."""
    rgb = [tuple(round(255 * c) for c in rgba[:3]) for rgba in (HEADING_RGBA, SETPOINT_RGBA, TRAIL_RGBA)]
    return [
        [(f"arrow: heading, fan: turn in 1/{fps:g} s", rgb[0])],
        [("setpoint", rgb[1]), (f"  path {TRAIL_S:g} s", rgb[2]), ("  failed", (255, 90, 80))],  # FAILED_RGBA, lighter
    ]


def _key(img, fps: float, left: int) -> None:
    """Draw :func:`key_lines` in a darkened box at the top right of img, in smaller type than the HUD, if it
    fits right of ``left`` (the HUD box's right edge) [px]."""
    import numpy as np

    atlas = _Atlas.get(max(7, round(img.shape[0] / 40)))
    masks = [np.concatenate([atlas.line(text, rgb) for text, rgb in parts], axis=1) for parts in key_lines(fps)]
    w = max(m.shape[1] for m in masks) + 12
    h = len(masks) * atlas.line_h + 8
    x0 = img.shape[1] - w - 4
    if x0 < left + 8:  # a narrow frame: the HUD first
        return
    box = img[4 : 4 + h, x0 : x0 + w]
    box //= 3
    for row, m in enumerate(masks):
        region = box[4 + row * atlas.line_h : 4 + row * atlas.line_h + m.shape[0], 6 : 6 + m.shape[1]]
        rh, rw = region.shape[:2]
        if rh and rw:
            np.maximum(region, m[:rh, :rw], out=region)


def _banner(img, text: str, rgb) -> None:
    """The verdict in larger coloured type, centred near the bottom."""
    atlas = _Atlas.get(max(9, round(img.shape[0] / 20)))
    w = atlas.width(text) + 12
    x0 = max(4, (img.shape[1] - w) // 2 + 4)
    y0 = max(4, img.shape[0] - atlas.line_h - 16)
    _text_box(img, text, atlas, x0, y0, rgb)


def _text_box(img, text: str, atlas, x0: int, y0: int, rgb) -> int:
    """The lines of ``text`` in a darkened box from (x0, y0); returns the box's right edge [px]."""
    import numpy as np

    masks = [atlas.line(line, rgb) for line in text.split("\n")]
    w = max(m.shape[1] for m in masks) + 12
    h = len(masks) * atlas.line_h + 8
    box = img[max(0, y0 - 4) : y0 - 4 + h, max(0, x0 - 4) : x0 - 4 + w]
    box //= 3
    for row, m in enumerate(masks):
        y = 4 + row * atlas.line_h
        region = box[y : y + m.shape[0], 6 : 6 + m.shape[1]]
        rh, rw = region.shape[:2]
        if rh and rw:
            np.maximum(region, m[:rh, :rw], out=region)
    return max(0, x0 - 4) + w


class _Atlas:
    """Per-size cache of white-on-black glyph masks from Pillow's default font."""

    _cache: dict = {}

    def __init__(self, size: int):
        from PIL import ImageFont

        try:
            self.font = ImageFont.load_default(size=size)
        except TypeError:  # Pillow < 10.1
            self.font = ImageFont.load_default()
        asc, desc = self.font.getmetrics()
        self.line_h = asc + desc + 3
        self.glyphs: dict = {}
        self.lines: dict = {}

    @classmethod
    def get(cls, size: int) -> _Atlas:
        if size not in cls._cache:
            cls._cache[size] = cls(size)
        return cls._cache[size]

    def glyph(self, ch: str):
        g = self.glyphs.get(ch)
        if g is None:
            import numpy as np
            from PIL import Image, ImageDraw

            adv = max(1, round(self.font.getlength(ch)))
            im = Image.new("L", (adv, self.line_h), 0)
            ImageDraw.Draw(im).text((0, 0), ch, font=self.font, fill=255)
            g = self.glyphs[ch] = np.asarray(im, dtype=np.uint8)
        return g

    def width(self, line: str) -> int:
        return sum(self.glyph(ch).shape[1] for ch in line)

    def line(self, text: str, rgb=None):
        """The line as an (line_h, width, 3) uint8 image, white or ``rgb``; recent lines are cached."""
        key = (text, rgb)
        m = self.lines.get(key)
        if m is None:
            import numpy as np

            m = np.concatenate([self.glyph(ch) for ch in text] or [np.zeros((self.line_h, 1), np.uint8)], axis=1)
            if rgb is None:
                m = np.repeat(m[:, :, None], 3, axis=2)
            else:
                m = (m[:, :, None].astype(np.uint16) * np.asarray(rgb, np.uint16) // 255).astype(np.uint8)
            if len(self.lines) > 256:
                self.lines.clear()
            self.lines[key] = m
        return m


if __name__ == "__main__":  # pragma: no cover
    sys.exit("use python -m hexfail_mj.fly")
