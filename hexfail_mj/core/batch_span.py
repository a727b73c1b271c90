"""A campaign's run in MuJoCo's batch: :func:`~hexfail_mj.core.loops.run_span` called from C by ``mjb_apply``.

MuJoCo's batch calls ``batch_span(m, d, sim, arg)`` for every live run on its
own threads (:mod:`hexfail_mj.sim.mjbatch`); ``arg`` is a :class:`Chunk`
packed into words (:mod:`.packing`). Each call flies run ``sim`` from its
next step ``k[sim]`` to the chunk's end ``k1`` in the run's own ``mjData``:
the same loop, control step and plant terms as a single flight, without
Python or a synchronisation between steps. A run that ends, or stops for a
plan (``NEEDS_PLAN``), returns earlier; ``k``, ``reason`` and ``done`` tell
the caller where each run is. A campaign of a Python controller (kind
EXTERNAL, :mod:`hexfail_mj.sim.user_batch`) calls it once per control period
with ``start`` set: each run flies the period its command was written for,
then starts the next control step
(:func:`~hexfail_mj.core.loops.control_start`, what a single flight's
:func:`~hexfail_mj.core.loops.span_start` does for run 0: events, state,
setpoint, IMU sample, estimate, residual detector), so that Python reads every
run's state for the next command.
"""

from __future__ import annotations

import types as pytypes
from typing import NamedTuple

import numba
import numpy as np
from numba import types
from numba.extending import intrinsic

from .features import EVERY_FEATURE, PAPER_FLIGHT, Features
from .jit import kernel
from .libmujoco import mj_step1
from .loops import NEEDS_PLAN, control_start, run_span
from .packing import f64_view, fingerprint, load_word, pack, unpacker

__all__ = ["Chunk", "NOT_RUN", "DATA_FIELDS", "batch_span", "batch_spans", "batch_span_address", "pack_chunk"]

#: ``reason`` of a run the last call did not fly (set by the caller before each call).
NOT_RUN = -2
#: The mjData arrays a run reads and writes, in the order of ``Chunk.offsets``.
DATA_FIELDS = ("qpos", "qvel", "ctrl", "qfrc_applied", "sensordata")


class Chunk(NamedTuple):
    """One ``mjb_apply`` call's argument (rows of the arrays are runs).

    check: :func:`~.packing.fingerprint` of this tuple's type (written into the packed words by
    :func:`pack_chunk`; the tuple itself may hold 0); k1: the step
    the chunk ends before; n_steps: the flight's last step; split: step with
    mj_step2/mj_step1; offsets (5,): byte offsets in mjData of the pointers
    to DATA_FIELDS; sizes (5,): nq, nv, nu, nsensordata and the free joint's
    first dof; tab ... rec, act, contact_sensors: :func:`run_span`'s
    arguments; ctrlrange (N, nu, 2): each run's actuator ranges (a killed
    motor's closed); k (N,): each run's next step; reason (N,): how its last
    call ended (0, an end reason, NEEDS_PLAN or NOT_RUN); done (N,); start: after a run reaches k1
    (not its end), start its control step k1 (:func:`~.loops.control_start`; a Python controller's campaign).
    """

    check: int
    k1: int
    n_steps: int
    split: bool
    offsets: np.ndarray
    sizes: np.ndarray
    tab: tuple
    pl: tuple
    runs: tuple
    me: tuple
    rec: tuple
    ctrlrange: np.ndarray
    act: np.ndarray
    contact_sensors: np.ndarray
    k: np.ndarray
    reason: np.ndarray
    done: np.ndarray
    start: bool = False


# What the body below reads from its compilation's own globals (batch_span): the unpacking of the Chunk's words
# and the fingerprint of the Chunk type that compilation is for.
_unpack = _compiled_check = None


def _batch_span(m, d, sim, arg):
    """Fly run ``sim`` (MuJoCo model ``m``, data ``d``) from step k[sim] to k1 of the Chunk at ``arg``
    (compiled once per :class:`~.features.Features` value, :func:`batch_span`; ``_unpack`` and
    ``_compiled_check`` are that compilation's)."""
    if load_word(arg) != _compiled_check():  # packed for another type than this code's: do nothing
        return
    c = _unpack(arg)
    o, z = c.offsets, c.sizes
    qpos = f64_view(load_word(d + o[0]), z[0])
    qvel = f64_view(load_word(d + o[1]), z[1])
    ctrl = f64_view(load_word(d + o[2]), z[2])
    xfrc = f64_view(load_word(d + o[3]) + 8 * z[4], 6)
    sensordata = f64_view(load_word(d + o[4]), z[3])
    i = np.int64(sim)
    if c.split:  # run_span's split step needs the current state's position and velocity stages
        mj_step1(m, d)
    _, reason, k = run_span(i, m, d, c.split, c.k[i], c.k1, c.n_steps, 0, c.tab, c.pl, c.runs, c.me, c.rec, qpos,
                            qvel, ctrl, xfrc, c.ctrlrange[i], c.act, sensordata, c.contact_sensors)  # fmt: skip
    c.k[i] = k
    c.reason[i] = reason
    c.done[i] = reason > 0 or (reason == 0 and c.k1 > c.n_steps)
    if c.start and reason == 0 and c.k1 <= c.n_steps:
        if control_start(i, c.k1, c.pl, c.runs, qpos, qvel, c.ctrlrange[i], c.act, c.tab.setpoint) == NEEDS_PLAN:
            c.reason[i] = NEEDS_PLAN  # a detection to take before the command (k[i] = k1)


_SIGNATURE = (types.intp, types.intp, types.int32, types.intp)  # mjfBatchFunc(m, d, sim, arg)
_KERNELS: dict = {}  # Features value -> (its batch_span, the box of the Chunk type it is compiled for)


def batch_span(features=PAPER_FLIGHT):
    """The compiled ``batch_span(m, d, sim, arg)`` for chunks whose ``pl.features`` is ``features``.

    Its C signature is MuJoCo's (``mjfBatchFunc``), the same for every Chunk,
    so the Chunk's type is a constant of the compiled code: one dispatcher per
    :class:`~.features.Features` value (cached under its own name), each with
    its own unpacking of the words and fingerprint of the type.
    """
    made = _KERNELS.get(features)
    if made is None:
        box: list = [None]  # set by batch_span_address before a compilation

        @intrinsic
        def compiled_check(typingctx):
            """The fingerprint of the Chunk type this code is compiled for (a constant)."""

            def codegen(context, builder, sig, args):
                return context.get_constant(types.int64, fingerprint(box[0]))

            return types.int64(), codegen

        fn = _batch_span
        scope = dict(fn.__globals__, _unpack=unpacker(lambda: box[0]), _compiled_check=compiled_check)
        clone = pytypes.FunctionType(fn.__code__, scope, "batch_span", fn.__defaults__, fn.__closure__)
        name = (
            "paper_flight"
            if features == PAPER_FLIGHT
            else "_".join(f for f, v in zip(Features._fields, features, strict=True) if v is not None)
        )
        clone.__qualname__ = f"batch_span__{name}"  # its own cache files
        clone.__module__, clone.__doc__ = fn.__module__, fn.__doc__
        made = _KERNELS[features] = (kernel(clone, python=True, c=True), box)  # MuJoCo's batch calls it from C
    return made[0]


def batch_spans() -> list:
    """:func:`batch_span` of both :class:`~.features.Features` values (for a look at the cache)."""
    return [batch_span(f) for f in (PAPER_FLIGHT, EVERY_FEATURE)]


def pack_chunk(chunk: Chunk, ty=None) -> np.ndarray:
    """The words of ``chunk`` (its ``check`` filled in); ``ty``: its numba type, if known."""
    ty = ty if ty is not None else numba.typeof(chunk)
    words = pack(chunk, ty)
    words[0] = fingerprint(ty)
    return words


def batch_span_address(chunk: Chunk) -> int:
    """The C address of :func:`batch_span` compiled (or loaded from the cache) for chunks of ``chunk``'s type."""
    disp = batch_span(chunk.pl.features)
    _KERNELS[chunk.pl.features][1][0] = numba.typeof(chunk)
    disp.compile(_SIGNATURE)
    cres = disp.overloads[_SIGNATURE]
    return cres.library.get_pointer_to_function(cres.fndesc.llvm_cfunc_wrapper_name)
