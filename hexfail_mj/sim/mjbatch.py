"""MuJoCo's batch API (``mujoco/mjbatch.h``) through ctypes, for what ``mujoco.batch.Batch`` does not expose.

A campaign flies each run in a compiled function that MuJoCo's batch calls
on its own threads, ``mjb_apply`` (the function steps the run's ``mjData``
with ``mj_step`` itself): the Python ``Batch`` offers ``step`` but not
``apply``, nor the ``mjBatch*`` it wraps. :class:`CBatch` makes its own
batch with ``mjb_makeBatch`` and calls the few functions the campaign needs.
ctypes releases the GIL for each call. :func:`data_offsets` finds where an
``mjData`` keeps the pointers of some of its arrays, for compiled code that
receives only the ``mjData*``.
"""

from __future__ import annotations

import ctypes
import weakref

import mujoco
import numpy as np

from ..core.libmujoco import library_path

__all__ = ["CBatch", "BatchCallError", "data_offsets"]

_lib = ctypes.CDLL(library_path())
_vp, _int = ctypes.c_void_p, ctypes.c_int


class _Config(ctypes.Structure):
    _fields_ = [("nthread", ctypes.c_int), ("persistent", ctypes.c_ubyte)]


_lib.mjb_makeBatch.restype = _vp
_lib.mjb_makeBatch.argtypes = [_vp, _int, ctypes.POINTER(_Config), ctypes.c_char_p, _int]
_lib.mjb_deleteBatch.argtypes = [_vp]
_lib.mjb_nstate.argtypes, _lib.mjb_nstate.restype = [_vp], _int
_lib.mjb_nthread.argtypes, _lib.mjb_nthread.restype = [_vp], _int
_lib.mjb_state.argtypes, _lib.mjb_state.restype = [_vp], _vp
_lib.mjb_stateComponent.argtypes, _lib.mjb_stateComponent.restype = [_vp, _int, ctypes.POINTER(_int)], _vp
_lib.mjb_warning.argtypes, _lib.mjb_warning.restype = [_vp], _vp
_lib.mjb_status.argtypes, _lib.mjb_status.restype = [_vp], _vp
_lib.mjb_error.argtypes, _lib.mjb_error.restype = [_vp, _int], ctypes.c_char_p
_lib.mjb_expand.argtypes = [_vp, ctypes.c_char_p, ctypes.POINTER(_int), ctypes.POINTER(_int)]
_lib.mjb_expand.restype = _vp
_lib.mjb_setConst.argtypes, _lib.mjb_setConst.restype = [_vp, _vp, _int], _int
_lib.mjb_reset.argtypes, _lib.mjb_reset.restype = [_vp, _vp, _int, _vp, _int], _int
_lib.mjb_forward.argtypes, _lib.mjb_forward.restype = [_vp, _vp, _int, _int], _int
_lib.mjb_step.argtypes, _lib.mjb_step.restype = [_vp, _vp, _int, _int, _int], _int
_lib.mjb_apply.argtypes, _lib.mjb_apply.restype = [_vp, _vp, _int, _vp, _vp, _int], _int


class BatchCallError(RuntimeError):
    """MuJoCo raised an error in some simulations of a call; ``ids`` lists them, ``messages`` their errors."""

    def __init__(self, call: str, ids, messages):
        self.ids, self.messages = list(ids), list(messages)
        super().__init__(f"{call}: MuJoCo failed in {len(self.ids)} simulation(s), first {self.messages[0]}")


def _view(address: int, shape, dtype) -> np.ndarray:
    count = int(np.prod(shape))
    buf = (ctypes.c_char * (count * np.dtype(dtype).itemsize)).from_address(address)
    return np.frombuffer(buf, dtype=dtype).reshape(shape)


class CBatch:
    """``nsim`` simulations of ``model`` in one persistent ``mjBatch`` on ``nthread`` threads (0: one per CPU).

    ``qpos``, ``qvel`` (nsim, nq / nv) are views of the state rows; ``warning`` (nsim,
    mjNWARNING, 2) the warning counters (lastinfo, number); ``status`` (nsim,) the outcome of each
    simulation's last call. The batch is freed when the object is.
    """

    def __init__(self, model: mujoco.MjModel, nsim: int, nthread: int = 0):
        error = ctypes.create_string_buffer(1000)
        ptr = _lib.mjb_makeBatch(model._address, int(nsim), ctypes.byref(_Config(int(nthread), 1)), error, 1000)
        if not ptr:
            raise RuntimeError(f"mjb_makeBatch: {error.value.decode()}")
        self._ptr, self.model, self.nsim = ptr, model, int(nsim)
        self._free = weakref.finalize(self, _lib.mjb_deleteBatch, ptr)
        self.nthread = _lib.mjb_nthread(ptr)
        nstate = _lib.mjb_nstate(ptr)
        state = _view(_lib.mjb_state(ptr), (self.nsim, nstate), np.float64)
        self.qpos = self._component(state, mujoco.mjtState.mjSTATE_QPOS)
        self.qvel = self._component(state, mujoco.mjtState.mjSTATE_QVEL)
        self.warning = _view(_lib.mjb_warning(ptr), (self.nsim, mujoco.mjtWarning.mjNWARNING.value, 2), np.int32)
        self.status = _view(_lib.mjb_status(ptr), (self.nsim,), np.int32)

    def _component(self, state: np.ndarray, component) -> np.ndarray:
        size = _int()
        ptr = _lib.mjb_stateComponent(self._ptr, int(component), ctypes.byref(size))
        start = (ptr - state.ctypes.data) // 8
        return state[:, start : start + size.value]

    def expand(self, name: str) -> np.ndarray:
        """Per-simulation values of model field ``name`` (nsim, size), to write."""
        size, elemsize = _int(), _int()
        ptr = _lib.mjb_expand(self._ptr, name.encode(), ctypes.byref(size), ctypes.byref(elemsize))
        if not ptr or elemsize.value != 8:
            raise ValueError(f"mjb_expand: {name!r} is not an mjtNum model field")
        return _view(ptr, (self.nsim, size.value), np.float64)

    def set_const(self) -> None:
        self._check("mjb_setConst", _lib.mjb_setConst(self._ptr, None, 0), None)

    def reset(self, keyframes, stage: int) -> None:
        """Reset every simulation to its keyframe (nsim ids), computing the stages up to ``stage``."""
        keys = np.ascontiguousarray(keyframes, dtype=np.int32)
        self._check("mjb_reset", _lib.mjb_reset(self._ptr, None, 0, keys.ctypes.data, int(stage)), None)

    def forward(self, stage: int) -> None:
        self._check("mjb_forward", _lib.mjb_forward(self._ptr, None, 0, int(stage)), None)

    def step(self, nstep: int, stage: int) -> None:
        """``nstep`` calls of mj_step on every simulation, then the stages up to ``stage``."""
        self._check("mjb_step", _lib.mjb_step(self._ptr, None, 0, int(nstep), int(stage)), None)

    def apply(self, func: int, ids: np.ndarray, arg: int) -> list[int]:
        """Run C function ``func(m, d, sim, arg)`` (an ``mjfBatchFunc`` address) on simulations ``ids``
        (sorted int32) on the batch's threads, saving each state back; returns the simulations in which
        MuJoCo raised an error (they keep the state they had before the call)."""
        failed = _lib.mjb_apply(self._ptr, ids.ctypes.data, int(ids.size), func, arg, 1)
        return [int(i) for i in ids if self.status[i]] if failed else []

    def error(self, sim: int) -> str:
        return _lib.mjb_error(self._ptr, int(sim)).decode(errors="replace")

    def _check(self, call: str, failed: int, ids) -> None:
        if failed:
            bad = [i for i in (range(self.nsim) if ids is None else ids) if self.status[i]]
            raise BatchCallError(call, bad, [f"simulation {i}: {self.error(i)}" for i in bad])


def data_offsets(model: mujoco.MjModel, names) -> dict[str, int]:
    """Byte offsets, within an ``mjData``, of the pointers to its arrays ``names`` (``"qpos"``, ...).

    Found by reading an ``mjData`` of ``model`` for the addresses of the arrays
    the Python bindings show, and checked on a second one: the layout of the
    struct belongs to the installed MuJoCo, not to this package.
    """
    found = [_find_pointers(mujoco.MjData(model), names) for _ in range(2)]
    if found[0] != found[1] or len(found[0]) != len(names):
        raise RuntimeError(f"could not locate mjData's pointers to {', '.join(names)}")
    return found[0]


def _find_pointers(data: mujoco.MjData, names) -> dict[str, int]:
    want = {getattr(data, n).ctypes.data: n for n in names}
    found: dict[str, int] = {}
    page, offset = 512, 0  # small reads: none goes far past the last pointer sought
    while len(found) < len(want) and offset < (1 << 24):  # the pointers follow mjData's statistics arrays
        words = _view(data._address + offset, (page // 8,), np.uint64)
        for j in np.flatnonzero(np.isin(words, np.array(list(want), dtype=np.uint64))):
            found.setdefault(want[int(words[j])], offset + 8 * int(j))
        offset += page
    return found
