"""libmujoco's stepping functions, callable from compiled code.

numba calls C functions that it knows by name once their library is loaded
into the process (:func:`llvmlite.binding.load_library_permanently`); the
compiled code refers to the symbol, so it caches on disk. Models and data
are passed as their addresses (``model._address``, ``data._address``).
"""

from __future__ import annotations

import glob
import os

import llvmlite.binding as llvm
import mujoco
from numba import types

__all__ = ["mj_step", "mj_step1", "mj_step2", "mj_forward", "library_path"]


def library_path() -> str:
    """The ``libmujoco.so`` shipped inside the mujoco package."""
    here = os.path.dirname(mujoco.__file__)
    found = sorted(glob.glob(os.path.join(here, "libmujoco.so*")) + glob.glob(os.path.join(here, "libmujoco*.dylib")))
    if not found:
        raise ImportError(f"no libmujoco shared library in {here}")
    return found[0]


llvm.load_library_permanently(library_path())

_signature = types.void(types.intp, types.intp)  # (const mjModel*, mjData*)
mj_step = types.ExternalFunction("mj_step", _signature)
mj_step1 = types.ExternalFunction("mj_step1", _signature)
mj_step2 = types.ExternalFunction("mj_step2", _signature)
mj_forward = types.ExternalFunction("mj_forward", _signature)
