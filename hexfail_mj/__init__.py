"""hexfail_mj: MuJoCo validation of hexacopter motor-failure management.

Importing the package first chooses the OpenGL backend (``MUJOCO_GL`` on a
headless machine, before anyone imports mujoco) and points mediapy at
imageio-ffmpeg's ffmpeg, both cheaply: see :mod:`hexfail_mj.viz.backends`.
"""

from .viz import backends as _backends

_backends.choose_gl_backend()
_backends.ffmpeg_for_mediapy()
