"""Offscreen video of a flight record (OSMesa by default, EGL as fallback).

``MUJOCO_GL`` must be set before mujoco is imported; :func:`ensure_gl`
does that (osmesa unless the user chose) and explains what to install when
the library is missing. Frames are taken at simulation times k / fps from
the record; the failed rotors turn red from the kill on; a HUD shows time,
failed motors, yaw rate and, at the end, the verdict.
"""

from __future__ import annotations

import ctypes.util
import os
import sys
import time
from pathlib import Path

__all__ = ["ensure_gl", "GLUnavailableError", "render_video", "frame_times"]


class GLUnavailableError(RuntimeError):
    """No offscreen OpenGL backend can be loaded."""


def ensure_gl() -> str:
    """Choose MUJOCO_GL (osmesa unless set) and check that it can load.

    Must run before the first ``import mujoco`` in the process to take effect
    (the CLI calls it first thing).
    """
    backend = os.environ.get("MUJOCO_GL")
    if backend is None:
        if ctypes.util.find_library("OSMesa"):
            backend = "osmesa"
        elif ctypes.util.find_library("EGL"):
            backend = "egl"
        else:
            raise GLUnavailableError("no offscreen OpenGL: install OSMesa (Debian: apt-get install libosmesa6) or EGL")
        os.environ["MUJOCO_GL"] = backend
        if backend == "osmesa":
            os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
    if backend == "osmesa" and not ctypes.util.find_library("OSMesa"):
        raise GLUnavailableError("MUJOCO_GL=osmesa but libOSMesa is missing: apt-get install libosmesa6")
    return backend


def frame_times(duration_s: float, fps: float):
    """Simulation times of the video frames: 0, 1/fps, ... up to duration."""
    import numpy as np

    n = int(np.floor(duration_s * fps + 1e-9)) + 1
    return np.arange(n) / fps


def _hud(rec, t: float, verdict_text: str | None) -> str:
    import numpy as np

    i = min(int(np.searchsorted(rec.t_s, t, side="right")) - 1, len(rec.t_s) - 1)
    failed = ",".join(str(j + 1) for j in rec.config.failed) or "none"
    dead = rec.config.failed and t >= rec.config.at_s
    lines = [
        f"t = {t:5.2f} s",
        f"failed: {failed}" + ("" if not rec.config.failed else (" (dead)" if dead else f" at {rec.config.at_s:g} s")),
        f"yaw rate {rec.x[i, 11]:+7.2f} rad/s",
    ]
    if verdict_text:
        lines.append(f"verdict: {verdict_text}")
    return "\n".join(lines)


def render_video(
    rec,
    path: str | Path,
    width: int = 640,
    height: int = 480,
    fps: float = 30.0,
    verdict_text: str | None = None,
    model=None,
) -> dict[str, float]:
    """Write the record as an mp4; returns wall times {render_s, encode_s, frames}.



    The file is written to a temporary name beside ``path`` and renamed when
    complete, so an interrupted render leaves no partial video.
    """
    ensure_gl()
    import imageio_ffmpeg
    import mediapy
    import mujoco
    import numpy as np

    from ..sim.model import load_model

    path = Path(path)
    mediapy.set_ffmpeg(imageio_ffmpeg.get_ffmpeg_exe())
    model = model or load_model(rec.config.params, rec.config.layout)
    model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
    model.vis.global_.offheight = max(model.vis.global_.offheight, height)
    data = mujoco.MjData(model)
    disc_ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"disc{i + 1}") for i in range(6)]
    failed_rgba = np.array([0.85, 0.0, 0.0, 0.95])
    # spin colours from the flown layout (the XML's are the paper's PNPNPN)
    spin_mat = {1: model.mat("ccw").id, -1: model.mat("cw").id}
    normal_mat = [spin_mat[s] for s in rec.config.layout.spin]
    normal_rgba = model.geom_rgba[disc_ids].copy()
    cam = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, "trackcom")
    t_frames = frame_times(float(rec.t_s[-1]), fps)
    opt = mujoco.MjvOption()
    tmp = path.with_name(f".{path.stem}.tmp.{os.getpid()}{path.suffix}")
    frames = np.empty((len(t_frames), height, width, 3), dtype=np.uint8)
    t0 = time.perf_counter()
    # Rendering first, encoding after: llvmpipe (OSMesa) renders on every core,
    # so an ffmpeg running alongside would only slow it down.
    with mujoco.Renderer(model, height=height, width=width) as renderer:
        # speed (DEVELOPERS.md): no shadows, reflections, haze or sky
        # (offsamples=0 in scene.xml turns multisampling off)
        for flag in ("mjRND_SHADOW", "mjRND_REFLECTION", "mjRND_HAZE", "mjRND_SKYBOX"):
            renderer.scene.flags[getattr(mujoco.mjtRndFlag, flag)] = False
        for j, t in enumerate(t_frames):
            i = min(int(np.searchsorted(rec.t_s, t, side="right")) - 1, len(rec.t_s) - 1)
            data.qpos[:7] = rec.qpos[i]
            mujoco.mj_kinematics(model, data)
            mujoco.mj_comPos(model, data)  # trackcom cameras follow subtree_com
            mujoco.mj_camlight(model, data)
            dead = bool(rec.config.failed) and t >= rec.config.at_s
            for k, g in enumerate(disc_ids):
                if dead and k in rec.config.failed:
                    model.geom_matid[g] = -1
                    model.geom_rgba[g] = failed_rgba
                else:
                    model.geom_matid[g] = normal_mat[k]
                    model.geom_rgba[g] = normal_rgba[k]
            renderer.update_scene(data, camera=cam, scene_option=opt)
            renderer.render(out=frames[j])
            _overlay(frames[j], _hud(rec, t, verdict_text if j == len(t_frames) - 1 else None))
    t1 = time.perf_counter()
    tmp = path.with_name(f".{path.stem}.tmp.{os.getpid()}{path.suffix}")
    try:
        mediapy.write_video(tmp, frames, fps=fps, ffmpeg_args=["-preset", "veryfast"])
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return {"render_s": t1 - t0, "encode_s": time.perf_counter() - t1, "frames": len(t_frames)}


def _overlay(img, text: str, x0: int = 8, y0: int = 8) -> None:
    """Draw the HUD text on a darkened box onto img (H, W, 3) in place.

    Glyphs are rasterised once per size by Pillow (:class:`_Atlas`) and then
    composed with numpy, so a frame's HUD costs a few dozen array copies.
    """
    atlas = _Atlas.get(max(7, round(img.shape[0] / 32)))
    lines = text.split("\n")
    w = max(atlas.width(line) for line in lines) + 12
    h = len(lines) * atlas.line_h + 8
    box = img[y0 - 4 : y0 - 4 + h, x0 - 4 : x0 - 4 + w]
    box //= 3
    for row, line in enumerate(lines):
        y = 4 + row * atlas.line_h
        x = 6
        for ch in line:
            glyph = atlas.glyph(ch)
            gh, gw = glyph.shape
            region = box[y : y + gh, x : x + gw]
            gh, gw = region.shape[:2]
            np_max(region, glyph[:gh, :gw, None], out=region)
            x += glyph.shape[1]


def np_max(a, b, out):
    import numpy as np

    np.maximum(a, b, out=out)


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


if __name__ == "__main__":  # pragma: no cover
    sys.exit("use python -m hexfail_mj.fly")
