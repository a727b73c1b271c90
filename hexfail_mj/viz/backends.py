"""The OpenGL backend and the ffmpeg binary, chosen cheaply when the package is imported.

Nothing here imports mujoco, mediapy or imageio_ffmpeg: ``import hexfail_mj``
(and so ``python -m hexfail_mj.analyze``) stays fast.

* :func:`choose_gl_backend` sets ``MUJOCO_GL`` on a headless Linux machine
  when the user has not, so that a ``mujoco`` imported afterwards renders
  offscreen (MuJoCo reads ``MUJOCO_GL`` once, at its import).
* :func:`ffmpeg_for_mediapy` points mediapy at imageio-ffmpeg's bundled
  binary when ``ffmpeg`` is not on ``PATH``: at once if mediapy is imported,
  otherwise by a one-shot import hook that runs right after ``import mediapy``.
"""

from __future__ import annotations

import os
import sys

__all__ = ["choose_gl_backend", "default_gl_backend", "has_library", "bundled_ffmpeg", "ffmpeg_for_mediapy"]

#: Where Debian, Fedora and friends keep shared libraries (checked before ldconfig).
_LIB_DIRS = (
    "/usr/lib/x86_64-linux-gnu",
    "/usr/lib/aarch64-linux-gnu",
    "/lib/x86_64-linux-gnu",
    "/lib/aarch64-linux-gnu",
    "/usr/lib64",
    "/usr/lib",
    "/usr/local/lib",
)


def has_library(name: str) -> bool:
    """Whether the shared library ``lib<name>.so*`` can be found (``name`` e.g. "OSMesa", "EGL").

    Looks in ``LD_LIBRARY_PATH`` and the usual folders first (a few
    directory listings); only when that finds nothing does it ask
    :func:`ctypes.util.find_library` (which runs ldconfig).
    """
    prefix = f"lib{name}.so"
    dirs = [d for d in os.environ.get("LD_LIBRARY_PATH", "").split(os.pathsep) if d] + list(_LIB_DIRS)
    for d in dirs:
        try:
            if any(n.startswith(prefix) for n in os.listdir(d)):
                return True
        except OSError:
            continue
    import ctypes.util

    return ctypes.util.find_library(name) is not None


def default_gl_backend() -> str | None:
    """The backend for this machine when ``MUJOCO_GL`` is unset.

    Returns
    -------
    str or None
        None where MuJoCo's default (GLFW) has a display to open, or off
        Linux; otherwise "osmesa", or "egl" when only EGL is installed.
    """
    if not sys.platform.startswith("linux"):
        return None
    if os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"):
        return None
    if not has_library("OSMesa") and has_library("EGL"):
        return "egl"
    return "osmesa"


def choose_gl_backend() -> str | None:
    """Set ``MUJOCO_GL`` to :func:`default_gl_backend` when it is unset; returns the value in force."""
    backend = os.environ.get("MUJOCO_GL")
    if backend:
        return backend
    backend = default_gl_backend()
    if backend:
        os.environ["MUJOCO_GL"] = backend
    return backend


def bundled_ffmpeg() -> str | None:
    """``IMAGEIO_FFMPEG_EXE``, or the ffmpeg that imageio-ffmpeg ships, found without importing it."""
    exe = os.environ.get("IMAGEIO_FFMPEG_EXE")
    if exe:
        return exe
    import importlib.util

    spec = importlib.util.find_spec("imageio_ffmpeg")
    if spec is None or not spec.submodule_search_locations:
        return None
    folder = os.path.join(list(spec.submodule_search_locations)[0], "binaries")
    try:
        names = sorted(n for n in os.listdir(folder) if n.startswith("ffmpeg") and not n.endswith(".md"))
    except OSError:
        return None
    return os.path.join(folder, names[-1]) if names else None


#: ffmpeg 9 removed ``-vsync`` (mediapy 1.2.7 still passes it to read videos);
#: ``-fps_mode`` takes its place since ffmpeg 5.1.
_VSYNC_TO_FPS_MODE = {
    "0": "passthrough",
    "1": "cfr",
    "2": "vfr",
    "passthrough": "passthrough",
    "cfr": "cfr",
    "vfr": "vfr",
}


def _fps_mode_args(args):
    args = list(args)
    for k in range(len(args) - 1):
        if args[k] == "-vsync" and args[k + 1] in _VSYNC_TO_FPS_MODE:
            args[k], args[k + 1] = "-fps_mode", _VSYNC_TO_FPS_MODE[args[k + 1]]
    return args


def _point_mediapy(mediapy) -> None:
    """Make mediapy run the bundled ffmpeg, translating ``-vsync`` for it."""
    exe = bundled_ffmpeg()
    if not exe:
        return
    mediapy.set_ffmpeg(exe)
    run = getattr(mediapy, "_run_ffmpeg", None)
    if run is not None and not getattr(run, "fps_mode_shim", False):

        def run_ffmpeg(ffmpeg_args, *args, **kwargs):
            return run(_fps_mode_args(ffmpeg_args), *args, **kwargs)

        run_ffmpeg.fps_mode_shim = True
        mediapy._run_ffmpeg = run_ffmpeg


class _MediapyHook:
    """One-shot import hook: calls :func:`_point_mediapy` right after mediapy's module has run."""

    def find_spec(self, name, path=None, target=None):
        if name != "mediapy":
            return None
        sys.meta_path.remove(self)
        import importlib.util

        spec = importlib.util.find_spec(name)
        if spec is not None and hasattr(spec.loader, "exec_module"):
            exec_module = spec.loader.exec_module

            def exec_then_point(module):
                exec_module(module)
                _point_mediapy(module)

            spec.loader.exec_module = exec_then_point
        return spec


def ffmpeg_for_mediapy() -> None:
    """Point mediapy at the bundled ffmpeg when none is on ``PATH`` (now, or when mediapy is imported)."""
    import shutil

    if shutil.which("ffmpeg"):
        return  # mediapy finds the system's own
    if "mediapy" in sys.modules:
        _point_mediapy(sys.modules["mediapy"])
    elif not any(isinstance(f, _MediapyHook) for f in sys.meta_path):
        sys.meta_path.insert(0, _MediapyHook())
