"""MuJoCo's batch API (``mujoco/mjbatch.h``) through ctypes, for what ``mujoco.batch.Batch`` does not expose.

A campaign flies each run in a compiled function that MuJoCo's batch calls
on its own threads, ``mjb_apply`` (the function steps the run's ``mjData``
itself, with ``mj_step2`` and ``mj_step1``): the Python ``Batch`` offers ``step`` but not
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


def _view(address: int, shape, dtype, owner=None) -> np.ndarray:
    """An array over memory at ``address`` that keeps ``owner`` (the batch that holds it) alive."""
    count = int(np.prod(shape))
    buf = (ctypes.c_char * (count * np.dtype(dtype).itemsize)).from_address(address)
    buf.owner = owner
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
        state = _view(_lib.mjb_state(ptr), (self.nsim, nstate), np.float64, self)
        self.qpos = self._component(state, mujoco.mjtState.mjSTATE_QPOS)
        self.qvel = self._component(state, mujoco.mjtState.mjSTATE_QVEL)
        self.warning = _view(_lib.mjb_warning(ptr), (self.nsim, mujoco.mjtWarning.mjNWARNING.value, 2), np.int32, self)
        self.status = _view(_lib.mjb_status(ptr), (self.nsim,), np.int32, self)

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
        return _view(ptr, (self.nsim, size.value), np.float64, self)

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

    def apply(self, func: int, ids, arg: int) -> list[int]:
        """Run C function ``func(m, d, sim, arg)`` (an ``mjfBatchFunc`` address) on simulations ``ids``
        (sorted, unique) on the batch's threads, saving each state back; returns the simulations in
        which MuJoCo raised an error (MuJoCo restores their state as it was before the call; what
        ``func`` wrote elsewhere stays)."""
        ids = np.ascontiguousarray(ids, dtype=np.int32)
        if ids.size and (ids[0] < 0 or ids[-1] >= self.nsim or np.any(np.diff(ids) <= 0)):
            raise ValueError(f"mjb_apply: ids must be sorted, unique and in [0, {self.nsim})")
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

    mjData keeps its array pointers in one block that starts with ``buffer``,
    right after the ``energy`` array, in the order of ``mujoco.introspect``'s
    description of the struct (the installed MuJoCo's header). The offsets are
    taken from that order and checked, on two ``mjData`` of ``model``, to hold
    the addresses of the arrays the Python bindings show.
    """
    from mujoco.introspect import ast_nodes, structs  # 0.2 s to import: only for a campaign

    fields = structs.STRUCTS["mjData"].fields
    order = [f.name for f in fields]
    first = order.index("buffer")
    if order[first - 1] != "energy" or any(
        not isinstance(fields[i].type, ast_nodes.PointerType)
        for i in range(first, max(order.index(n) for n in names) + 1)
    ):
        raise RuntimeError("this MuJoCo's mjData does not keep its array pointers after energy")
    out = {}
    for _ in range(2):
        data = mujoco.MjData(model)
        base = data.energy.ctypes.data - data._address + data.energy.nbytes
        out = {n: base + 8 * (order.index(n) - first) for n in names}
        for n, off in out.items():
            if ctypes.c_uint64.from_address(data._address + off).value != getattr(data, n).ctypes.data:
                raise RuntimeError(f"could not locate mjData's pointer to {n}")
    return out
