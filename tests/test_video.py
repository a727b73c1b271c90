"""Offscreen video of a record: readable mp4, verdict timing, HUD and scene aids, streaming, GL set-up."""

import dataclasses
import math
import os
import subprocess
import sys
import textwrap
import tracemalloc

import imageio_ffmpeg
import numpy as np
import pytest

from hexfail_mj.sim.flight import FlightConfig, fly
from hexfail_mj.viz import video
from hexfail_mj.viz.video import (
    GLUnavailableError,
    camera_distance,
    camera_framing,
    ensure_gl,
    frame_times,
    hud_text,
    iter_frames,
    render_video,
    scene_decorations,
    video_timeline,
)


def read_frames(path):
    gen = imageio_ffmpeg.read_frames(str(path))
    meta = next(gen)
    w, h = meta["size"]
    return meta, np.stack([np.frombuffer(f, np.uint8).reshape(h, w, 3) for f in gen])


@pytest.fixture(scope="module")
def case5():
    return fly(FlightConfig(failed=(1, 3, 5), at_s=0.5, duration_s=1.5))


@pytest.fixture(scope="module")
def video_file(case5, tmp_path_factory):
    path = tmp_path_factory.mktemp("v") / "case5.mp4"
    info = render_video(case5, path, width=160, height=120, fps=10, verdict_text="yaw_sacrificed")
    return path, info


def drifting(rec, speed_m_s=0.8):
    """The record of a vehicle sliding north at a steady speed (a lost vehicle that looks level)."""
    d = speed_m_s * rec.t_s
    q, x = rec.qpos.copy(), rec.x.copy()
    q[:, 0] += d
    x[:, 0] += d
    return dataclasses.replace(rec, qpos=q, x=x)


# --------------------------------------------------------------- file, timeline


def test_frame_count_and_size(case5, video_file):
    """16 frames of flight, then the end held so that the verdict shows 2 s (20 frames at 10 fps)."""
    path, info = video_file
    meta, frames = read_frames(path)
    assert meta["fps"] == 10 and frames.shape[1:] == (120, 160, 3)
    t, on = video_timeline(case5, 10)
    assert len(frames) == info["frames"] == len(t) == 16 + 9
    assert on.sum() == 20 and on[-20:].all()


def test_frames_change(video_file):
    _, frames = read_frames(video_file[0])
    diffs = [np.abs(frames[i + 1].astype(int) - frames[i]).mean() for i in range(15)]
    assert min(diffs) > 0.05  # the HUD clock alone changes every frame


def test_verdict_shows_for_the_last_two_seconds():
    """A full-length flight: the verdict is on exactly the frames of its last 2 s, no frame held."""
    rec = fly(FlightConfig(failed=(1,), at_s=0.5, duration_s=4.0))
    t, on = video_timeline(rec, 30)
    assert np.array_equal(t, frame_times(4.0, 30)) and len(t) == 121
    assert on.sum() == 60 and on[-60:].all() and not on[:-60].any()
    assert t[~on].max() == pytest.approx(2.0) and t[on].min() == pytest.approx(2.0 + 1 / 30)


def test_verdict_never_before_the_kill_and_held_after_an_early_end():
    """Motors 1,2,3 flip the vehicle within a second: the verdict starts at the kill and the end is held."""
    rec = fly(FlightConfig(failed=(1, 2, 3), at_s=0.5, duration_s=4.0))
    assert rec.end_reason == "attitude_lost"
    t, on = video_timeline(rec, 10)
    assert on.sum() == 20 and not on[t < 0.5 - 1e-9].any()
    held = t[len(frame_times(rec.t_s[-1], 10)) :]
    assert len(held) > 0 and np.all(held == rec.t_s[-1])


def red_pixels(img):
    """Pixels of the failed-rotor red: saturated red hue (the live rotors are amber, r ~ g)."""
    r, g, b = img[..., 0].astype(int), img[..., 1].astype(int), img[..., 2].astype(int)
    return int(np.sum((r > 80) & (r > 3 * g + 20) & (r > 3 * b + 20)))


def test_failed_rotors_marked_after_kill(video_file):
    """Frames before the kill show no failed-rotor red; frames after show it."""
    _, frames = read_frames(video_file[0])
    assert red_pixels(frames[2]) < 5  # t = 0.2 s, before the kill at 0.5 s
    assert red_pixels(frames[10]) > 50  # t = 1.0 s


# -------------------------------------------------------------------------- HUD


def test_hud_text(case5):
    before = hud_text(case5, 0.2)
    after = hud_text(case5, 1.0)
    assert "motors 1,3,5 fail at 0.50 s" in before and "controller: healthy" in before
    assert "motors 1,3,5 dead since 0.50 s" in after and "controller: switched at 0.50 s" in after
    i = np.searchsorted(case5.t_s, 1.0)
    e = np.linalg.norm(case5.x[i, :3] - case5.setpoint[:3])
    assert f"pos error {e:6.3f} m" in after
    assert f"yaw rate {case5.x[i, 11]:+7.2f} rad/s" in after
    assert case5.x[i, 11] < -1 and "anticlockwise" in after  # Case 5 spins anticlockwise seen from above


def test_hud_shows_a_drift():
    rec = drifting(fly(FlightConfig(duration_s=2.0)))
    e = rec.x[-1, :3] - rec.setpoint[:3]
    assert e[0] > 1.55  # 1.6 m north of the setpoint, level and steady
    assert f"pos error {np.linalg.norm(e):6.3f} m  (N {e[0]:+.2f} E {e[1]:+.2f} D {e[2]:+.2f})" in hud_text(rec, 2.0)


# ---------------------------------------------------------------- scene aids


def nose_direction(qpos):
    """Body x axis of MuJoCo's quaternion, in the world's horizontal plane."""
    w, x, y, z = qpos[3:7]
    v = np.array([1 - 2 * (y * y + z * z), 2 * (x * y + w * z)])
    return v / np.linalg.norm(v)


def test_scene_decorations_setpoint_trail_and_heading(case5):
    """The setpoint sits at the hover (MuJoCo z up); the trail fades with age; the arrow points along the nose."""
    rec = drifting(case5)
    t = 1.5
    decos = scene_decorations(rec, t, fps=30)
    kinds = [d.kind for d in decos]
    sp = next(d for d in decos if d.kind == "setpoint")
    assert sp.points[0] == pytest.approx((0.0, 0.0, rec.config.altitude_m))
    error = next(d for d in decos if d.kind == "error")
    assert error.points[0] == pytest.approx(tuple(rec.qpos[-1, :3])) and error.points[1] == sp.points[0]
    trail = [d for d in decos if d.kind == "trail"]
    assert len(trail) >= 10
    alphas = [d.rgba[3] for d in trail]
    assert all(a > b for a, b in zip(alphas, alphas[1:], strict=False))
    assert trail[0].points[0] == pytest.approx(tuple(rec.qpos[-1, :3]))
    arrow = next(d for d in decos if d.kind == "heading")
    (x0, y0, _), (x1, y1, _) = arrow.points
    direction = np.array([x1 - x0, y1 - y0]) / math.hypot(x1 - x0, y1 - y0)
    assert direction == pytest.approx(nose_direction(rec.qpos[-1]), abs=1e-6)
    assert kinds.count("setpoint") == 1


def test_heading_fan_spans_the_turn_of_one_frame(case5):
    """At the end of Case 5 the vehicle turns more per frame than the fan's step: the fan covers that turn."""
    t, fps = 1.5, 10
    i, j = np.searchsorted(case5.t_s, t), np.searchsorted(case5.t_s, t - 1 / fps)
    turn = abs(np.unwrap(case5.x[:, 5])[i] - np.unwrap(case5.x[:, 5])[j])
    fan = [d for d in scene_decorations(case5, t, fps) if d.kind == "fan"]
    assert turn > video.FAN_STEP_RAD and len(fan) == math.ceil(turn / video.FAN_STEP_RAD)
    centre = fan[0].points[0]
    angles = [math.atan2(p[1] - centre[1], p[0] - centre[0]) for d in fan for p in d.points[1:]]
    spanned = abs(np.unwrap(angles)[-1] - np.unwrap(angles)[0])
    assert spanned == pytest.approx(turn, rel=1e-6)
    assert fan[0].rgba[3] > fan[-1].rgba[3]  # opaque at the arrow, fading behind it
    # a hover has no fan
    assert not [d for d in scene_decorations(case5, 0.3, fps) if d.kind == "fan"]


def test_heading_fan_is_at_most_one_turn():
    rec = fly(FlightConfig(failed=(1, 3, 5), at_s=0.5, duration_s=6.0))
    assert abs(rec.x[-1, 11]) / 5 > 2 * math.pi  # more than a turn per frame at 5 fps
    fan = [d for d in scene_decorations(rec, 6.0, 5) if d.kind == "fan"]
    assert len(fan) == video.FAN_MAX_TRIANGLES


def test_camera_keeps_the_setpoint_in_view():
    """Near the setpoint (within 0.8 hover distances, 2.08 m for Table 1) the camera frames both; farther it
    returns to the vehicle, continuously (issue 19, item 10: 8.5 m above its setpoint the vehicle was a speck
    at the top edge, under the HUD)."""
    lookat, dist = camera_framing((2.0, 0.0, 2.0), (0.0, 0.0, 2.0))
    assert lookat == pytest.approx((1.0, 0.0, 2.0)) and dist == pytest.approx(video.CAMERA_DISTANCE_M + 2.2)
    F = video.CAMERA_FRAMED_SPAN * video.CAMERA_DISTANCE_M
    lookat, dist = camera_framing((0.0, 0.0, 10.25), (0.0, 0.0, 2.0))  # 8.25 m above (realistic Case 5)
    assert lookat == pytest.approx((0.0, 0.0, 10.25 - F * F / (2 * 8.25)))
    assert dist == pytest.approx(2.6 + 1.1 * F**2 / 8.25)
    edge = [camera_framing((0.0, 0.0, 2.0 + F + e), (0.0, 0.0, 2.0)) for e in (-1e-9, 1e-9)]
    assert edge[0][1] == pytest.approx(edge[1][1], abs=1e-8)


def test_climbing_vehicle_stays_large_and_clear_of_the_hud(monkeypatch):
    """A vehicle 8 m above its setpoint: its discs fill as much of the frame as in a hover (within 25 %), in
    the middle half of its height, below the HUD's box; the key to the aids (heading fan, setpoint, trail, red
    rotors; issue 19, item 10: the fan was not explained) is drawn at the top right with the HUD, in the aids'
    colours, where it fits beside the HUD (640 x 480 here)."""
    hover = fly(FlightConfig(duration_s=0.3))
    q, x = hover.qpos.copy(), hover.x.copy()
    q[:, 2] += 8.0
    x[:, 2] -= 8.0
    high = dataclasses.replace(hover, qpos=q, x=x)

    def discs(rec):
        img = render_last(rec, monkeypatch, keep=(), hud=False)
        rows, cols = np.nonzero((img.max(axis=2) - img.min(axis=2)) > 90)
        return rows.min(), rows.max(), cols.max() - cols.min() + 1

    top, bottom, width = discs(high)
    assert width == pytest.approx(discs(hover)[2], rel=0.25)
    assert 240 / 4 < top and bottom < 3 * 240 / 4
    lines = video.key_lines(10.0)
    assert [[text.strip() for text, _ in parts] for parts in lines] == [
        ["arrow: heading, fan: turn in 1/10 s"], ["setpoint", "path 3 s", "failed"]]  # fmt: skip
    assert [rgb for parts in lines for _, rgb in parts][:3] == [(255, 230, 0), (255, 0, 255), (0, 230, 255)]

    def frame(hud):
        if not hud:
            monkeypatch.setattr(video, "hud_text", lambda rec, t: " ")
        (out,) = [f.astype(int) for _, f in iter_frames(high, 640, 480, 10, None, times=[0.3])]
        monkeypatch.undo()
        return out

    drawn = np.any(frame(True) != frame(False), axis=2)
    assert drawn[:40, 400:].sum() > 300 and not drawn[:, 340:380].any()  # the key top right, apart from the HUD


def render_last(rec, monkeypatch, keep=None, hud=True):
    if keep is not None:
        full = video.scene_decorations
        monkeypatch.setattr(video, "scene_decorations", lambda *a, **k: [d for d in full(*a, **k) if d.kind in keep])
    if not hud:
        monkeypatch.setattr(video, "hud_text", lambda rec, t: " ")
    # the video's last frame alone (frames are rendered from the record at their time, not from the one before)
    last = frame_times(float(rec.t_s[-1]), 10)[-1:]
    (out,) = [frame.copy() for _, frame in iter_frames(rec, 320, 240, 10, None, times=last)]
    monkeypatch.undo()
    return out.astype(int)


def test_setpoint_trail_and_hud_are_drawn(monkeypatch):
    """Pixel checks on a drifting vehicle: each aid changes the frame where it is drawn."""
    rec = drifting(fly(FlightConfig(duration_s=2.0)))
    everything = render_last(rec, monkeypatch)
    kinds = {"setpoint", "setpoint_drop", "error", "trail", "heading", "fan"}
    for kind in ("setpoint", "trail", "error"):
        without = render_last(rec, monkeypatch, keep=kinds - {kind})
        changed = np.any(everything != without, axis=2)
        assert changed.sum() > 15, kind
    no_hud = render_last(rec, monkeypatch, hud=False)
    hud = np.any(everything != no_hud, axis=2)
    assert hud[:60, :160].sum() > 300 and hud[120:].sum() == 0  # the HUD's box is top left


def vehicle_width_px(af, monkeypatch) -> int:
    """Horizontal extent [px] of the coloured rotor discs in a 320 x 240 hover frame (no aids, no HUD)."""
    img = render_last(fly(FlightConfig(airframe=af, duration_s=0.3)), monkeypatch, keep=(), hud=False)
    coloured = np.flatnonzero(((img.max(axis=2) - img.min(axis=2)) > 90).any(axis=0))
    return int(coloured[-1] - coloured[0] + 1)


def test_camera_distance_follows_the_airframe_size(monkeypatch):
    """Table 1's vehicle keeps its 2.6 m; a smaller airframe is filmed from closer, in proportion to its arm,
    so that it fills the frame as Table 1's does (at 2.6 m the 0.24-0.28 m arms were half as wide); a tiny
    one stops at the 1.2 m that keeps the setpoint and trail in view."""
    from hexfail_mj.analysis.airframe import PAPER, planar_airframe
    from hexfail_mj.analysis.airframe_file import load_airframe

    assert camera_distance(PAPER) == video.CAMERA_DISTANCE_M == 2.6 and camera_distance(None) == 2.6
    octo = load_airframe("octo-x")
    assert camera_distance(octo) == pytest.approx(2.6 * octo.arm / 0.5, rel=1e-12)
    tiny = planar_airframe("tiny", [45, 135, -135, -45], [1, -1, 1, -1], arm_m=0.05, b=1e-7, d=1e-9, m=0.03,
                           Ixx=1e-5, Iyy=1e-5, Izz=2e-5)  # fmt: skip
    assert camera_distance(tiny) == video.CAMERA_MIN_DISTANCE_M == 1.2
    paper = vehicle_width_px("paper", monkeypatch)
    for name in ("octo-x", "coax-x8", "hexa-x"):
        assert vehicle_width_px(name, monkeypatch) == pytest.approx(paper, rel=0.1), name


def banner_pixels(img, rgb):
    d = np.abs(img[img.shape[0] // 2 :].astype(int) - np.array(rgb)).sum(axis=2)
    return int((d < 60).sum())


def test_verdict_banner_frames(case5):
    """The verdict's coloured banner is on the frames video_timeline marks, and only there."""
    t, on = video_timeline(case5, 10)
    shown = [banner_pixels(f, video.VERDICT_COLOURS["lost"]) > 20 for _, f in iter_frames(case5, 320, 240, 10, "lost")]
    assert shown == on.tolist()


def test_multisampling_smooths_edges(case5):
    """A model with offsamples set blends the edge pixels: where it changes the frame, it has many more colours."""
    from hexfail_mj.sim.model import load_model

    def first_frame(offsamples):
        model = load_model(case5.config.airframe)
        assert model.vis.quality.offsamples == 0  # off by default
        model.vis.quality.offsamples = offsamples
        frames = iter_frames(case5, 320, 240, 10, None, model)
        frame = next(frames)[1].copy()
        frames.close()
        return frame

    plain, smooth = first_frame(0), first_frame(4)
    edges = np.any(plain != smooth, axis=2)
    assert edges.sum() > 300
    assert len(np.unique(smooth[edges], axis=0)) > 1.5 * len(np.unique(plain[edges], axis=0))


# ----------------------------------------------------------------- streaming


def test_memory_does_not_grow_with_length(tmp_path):
    """Frames are streamed to the encoder: 4 s of video needs no more memory than 1 s.

    Holding the frames, the longer video would need 30 more frames of 320 x 240 x 3 bytes (6.9 MB).
    """
    peaks = []
    for duration in (1.0, 4.0):
        rec = fly(FlightConfig(duration_s=duration))
        tracemalloc.start()
        render_video(rec, tmp_path / f"{duration}.mp4", width=320, height=240, fps=10)
        peaks.append(tracemalloc.get_traced_memory()[1])
        tracemalloc.stop()
    assert peaks[1] < peaks[0] + 1_000_000


def test_no_partial_file_on_failure(tmp_path, monkeypatch):
    """An encoder that dies half-way leaves neither the video nor its temporary file."""
    import mediapy

    class BrokenWriter:
        def __init__(self, path, shape, **kw):
            self.path, self.n = path, 0

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            return False

        def add_image(self, image):
            with open(self.path, "ab") as f:
                f.write(image.tobytes())
            self.n += 1
            if self.n == 3:
                raise OSError("disk full")

    monkeypatch.setattr(mediapy, "VideoWriter", BrokenWriter)
    rec = fly(FlightConfig(duration_s=0.5))
    with pytest.raises(OSError, match="disk full"):
        render_video(rec, tmp_path / "x.mp4", width=160, height=120, fps=10)
    assert list(tmp_path.iterdir()) == []


def test_gl_failure_is_reported_as_such(tmp_path, monkeypatch):
    """No OpenGL context: the GL error surfaces (not an encoder's), before ffmpeg is started, and nothing is left."""
    import mediapy

    def no_context(backend, width, height):
        raise GLUnavailableError(f"MUJOCO_GL={backend}: cannot open an OpenGL context (test)")

    def no_writer(*a, **k):
        raise AssertionError("ffmpeg started")

    monkeypatch.setattr(video, "_open_gl_context", no_context)
    monkeypatch.setattr(video, "_GL_CONTEXTS", {})  # as in a new process: no context kept from an earlier video
    monkeypatch.setattr(mediapy, "VideoWriter", no_writer)
    with pytest.raises(GLUnavailableError, match="cannot open an OpenGL context"):
        render_video(fly(FlightConfig(duration_s=0.2)), tmp_path / "x.mp4", 160, 120, 10)
    assert list(tmp_path.iterdir()) == []


# --------------------------------------------------------------------- OpenGL


def test_gl_errors_name_the_backend(monkeypatch):
    monkeypatch.setenv("MUJOCO_GL", "glfw")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(GLUnavailableError, match="MUJOCO_GL=glfw needs a display"):
        ensure_gl()
    monkeypatch.setenv("MUJOCO_GL", "osmesa")
    monkeypatch.setattr(video.backends, "has_library", lambda name: False)
    with pytest.raises(GLUnavailableError, match="MUJOCO_GL=osmesa but libOSMesa is missing"):
        ensure_gl()
    monkeypatch.setenv("MUJOCO_GL", "egl")
    with pytest.raises(GLUnavailableError, match="MUJOCO_GL=egl but libEGL is missing"):
        ensure_gl()


def clean_env(bin_dir):
    """A user's shell on a headless machine: no MUJOCO_GL, no DISPLAY, and no ffmpeg on PATH whatever the
    machine has: PATH is ``bin_dir``, a new empty folder (python is started by its full path). The numba
    cache this run uses is kept (``NUMBA_CACHE_DIR``, if set), so that the script loads the compiled core
    ``make install`` built instead of compiling into ``~/.cache`` when that is cold."""
    bin_dir.mkdir(exist_ok=True)
    assert not any(bin_dir.iterdir())
    env = {"PATH": str(bin_dir), "HOME": os.environ.get("HOME", "/")}
    if "NUMBA_CACHE_DIR" in os.environ:
        env["NUMBA_CACHE_DIR"] = os.environ["NUMBA_CACHE_DIR"]
    return env


def run_script(code, bin_dir):
    return subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)], env=clean_env(bin_dir), capture_output=True, text=True,
        timeout=120,
    )  # fmt: skip


def test_render_video_after_mujoco_was_imported_first(tmp_path):
    """A script that imports mujoco before hexfail_mj, with MUJOCO_GL unset and no display, renders."""
    out = tmp_path / "v.mp4"
    r = run_script(
        f"""
        import os
        import mujoco
        assert "MUJOCO_GL" not in os.environ
        from hexfail_mj.sim.flight import FlightConfig, fly
        from hexfail_mj.viz.video import render_video
        info = render_video(fly(FlightConfig(duration_s=0.3)), {str(out)!r}, 160, 120, 10)
        print(info["frames"])
        """,
        tmp_path / "bin",
    )
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["4"] and out.stat().st_size > 1000
    assert "GLFW" not in r.stderr and "Error" not in r.stderr


def test_import_chooses_the_gl_backend_before_mujoco(tmp_path):
    """``import hexfail_mj`` first: MUJOCO_GL is set, so mujoco's own Renderer works offscreen too."""
    r = run_script(
        """
        import os, hexfail_mj, mujoco
        print(os.environ["MUJOCO_GL"])
        m = mujoco.MjModel.from_xml_string("<mujoco><worldbody><geom size='1'/></worldbody></mujoco>")
        with mujoco.Renderer(m, 32, 32) as r:
            r.update_scene(mujoco.MjData(m))
            print(r.render().shape)
        """,
        tmp_path / "bin",
    )
    assert r.returncode == 0, r.stderr
    assert r.stdout.split("\n")[:2] == ["osmesa", "(32, 32, 3)"]


# --------------------------------------------------------------------- ffmpeg


@pytest.mark.parametrize("order", ["hexfail_mj, mediapy", "mediapy, hexfail_mj"])
def test_mediapy_finds_ffmpeg(order, tmp_path):
    """With no ffmpeg on PATH, mediapy writes and reads videos once hexfail_mj is imported (either order)."""
    path = tmp_path / "m.mp4"
    r = run_script(
        f"""
        import shutil, numpy as np
        assert shutil.which("ffmpeg") is None
        import {order}
        v = np.zeros((5, 32, 48, 3), np.uint8)
        v[:, :, :, 0] = np.arange(5)[:, None, None] * 50
        mediapy.write_video({str(path)!r}, v, fps=5)
        print(mediapy.read_video({str(path)!r}).shape)
        """,
        tmp_path / "bin",
    )
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "(5, 32, 48, 3)"


def test_import_stays_light(tmp_path):
    """Importing the package loads neither mediapy nor imageio_ffmpeg nor mujoco."""
    r = run_script(
        "import sys, hexfail_mj; print(sorted({'mediapy', 'imageio_ffmpeg', 'mujoco'} & set(sys.modules)))",
        tmp_path / "bin",
    )
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "[]"


def test_landing_verdict_never_before_the_touchdown():
    """A landing's banner announces its touchdown: no frame before the touchdown shows it (it showed for the
    flight's last 2 s, which begin 1 s before a touchdown: issue 19, item 8)."""
    from hexfail_mj.core.landing import TD_T

    rec = fly(FlightConfig(failed=(1, 3, 5), at_s=0.5, land=True, land_after_s=0.2, descent_rate_m_s=1.0,
                           altitude_m=1.0))  # fmt: skip
    touchdown = float(rec.touchdown[TD_T])
    assert np.isfinite(touchdown) and rec.t_s[-1] - touchdown < 2.0  # the old rule would have shown it earlier
    t, on = video_timeline(rec, 30)
    assert on.any() and not on[t < touchdown - 1e-9].any()


def test_disc_colours_show_eta_and_rotors_at_rest():
    """Rotor discs (issue 19, item 10): a partial motor is drawn between its spin colour and the dead red by the
    share it lost (not the red of a dead one); a rotor the trim holds at rest (Case 1's motor 4, opposite the
    dead motor 1) is grey, not its spinning blue or amber; the dead one red."""
    from hexfail_mj.viz.video import FAILED_RGBA, STOPPED_RGBA, disc_colours

    spin = [(0.2, 0.6, 1.0, 0.55) if k % 2 == 0 else (1.0, 0.6, 0.1, 0.55) for k in range(6)]
    case1 = fly(FlightConfig(failed=(1,), at_s=0.5, duration_s=1.0))
    c = disc_colours(case1, 0.9, -1, spin)
    assert c[0] == FAILED_RGBA and c[3] == STOPPED_RGBA and c[1] == spin[1] and c[2] == spin[2]
    assert disc_colours(case1, 0.2, 0, spin) == tuple(spin)  # before the kill: every rotor spins
    partial = fly(FlightConfig(failures="2:0.6", at_s=0.5, duration_s=1.0))
    c2 = disc_colours(partial, 0.9, -1, spin)[1]
    np.testing.assert_allclose(c2, 0.6 * np.array(spin[1]) + 0.4 * np.array(FAILED_RGBA))
