"""Arguments for compiled code that C calls: a NamedTuple of arrays and scalars as one block of words.

MuJoCo's batch runs a function on its own threads with one ``void*`` of the
caller's (``mjb_apply``; :mod:`hexfail_mj.sim.mjbatch`). The core's kernels take
NamedTuples of arrays (:class:`~hexfail_mj.core.step.Runs` and the tables), so
:func:`pack` writes such a tuple as int64 words, in the order of its numba
type: for an array its data address, shape and strides (bytes), for a scalar
its value (a float's bits). :func:`unpacker` makes the intrinsic that rebuilds
the tuple from the address of those words inside compiled code, without
copying: the arrays are views of the caller's, which must outlive the call.

The compiled function is cached with its type: :func:`fingerprint` is a
checksum of the type, which the caller packs beside the words and the
function compares with the one it was compiled for.
"""

from __future__ import annotations

import zlib

import llvmlite.ir as ir
import numpy as np
from numba import types
from numba.extending import intrinsic
from numba.np.arrayobj import make_array, populate_array
from numba.np.numpy_support import as_dtype

__all__ = ["pack", "unpacker", "fingerprint", "load_word", "f64_view"]

_I64 = ir.IntType(64)


def fingerprint(ty) -> int:
    """A checksum of numba type ``ty`` (its text), to tell compiled code made for another type."""
    return zlib.crc32(str(ty).encode())


def pack(obj, ty) -> np.ndarray:
    """The words of ``obj`` (NamedTuples, tuples, arrays, ints, floats, bools, None) of numba type ``ty``;
    TypeError for an array whose dtype, dimensions or contiguity is not the type's."""
    out: list[int] = []
    _pack(obj, ty, out)
    return np.array(out, dtype=np.int64)


def _pack(obj, ty, out: list) -> None:
    if isinstance(ty, types.BaseTuple):
        for o, t in zip(obj, ty.types, strict=True):
            _pack(o, t, out)
    elif isinstance(ty, types.Array):
        if (
            not isinstance(obj, np.ndarray) or obj.dtype != as_dtype(ty.dtype) or obj.ndim != ty.ndim
            or (ty.layout == "C" and not obj.flags.c_contiguous)
        ):  # fmt: skip
            raise TypeError(f"cannot pack {getattr(obj, 'dtype', type(obj))} {getattr(obj, 'shape', '')} as a {ty}")
        out.append(obj.ctypes.data)
        out.extend(obj.shape)
        out.extend(obj.strides)
    elif isinstance(ty, types.Float):
        out.append(int(np.float64(obj).view(np.int64)))
    elif isinstance(ty, (types.Integer, types.Boolean)):
        out.append(int(obj))
    elif isinstance(ty, types.NoneType):  # no words (Plant.features: a part left out)
        pass
    else:
        raise TypeError(f"cannot pack a {ty}")


def _build(context, builder, ty, base, pos: int):
    """The LLVM value of type ``ty`` from the words at ``base + pos``; returns (value, next position)."""

    def word(p):
        return builder.load(builder.gep(base, [ir.Constant(_I64, p)]))

    if isinstance(ty, types.BaseTuple):
        values = []
        for t in ty.types:
            v, pos = _build(context, builder, t, base, pos)
            values.append(v)
        return context.make_tuple(builder, ty, values), pos
    if isinstance(ty, types.Array):
        ary = make_array(ty)(context, builder)
        data = builder.inttoptr(word(pos), ary.data.type)
        shape = [word(pos + 1 + a) for a in range(ty.ndim)]
        strides = [word(pos + 1 + ty.ndim + a) for a in range(ty.ndim)]
        itemsize = context.get_constant(types.intp, context.get_abi_sizeof(context.get_data_type(ty.dtype)))
        populate_array(ary, data=data, shape=shape, strides=strides, itemsize=itemsize, meminfo=None)
        return ary._getvalue(), pos + 1 + 2 * ty.ndim
    if isinstance(ty, types.NoneType):
        return context.get_dummy_value(), pos
    w = word(pos)
    if isinstance(ty, types.Boolean):
        return builder.icmp_unsigned("!=", w, ir.Constant(_I64, 0)), pos + 1
    if isinstance(ty, types.Integer):
        lt = context.get_value_type(ty)
        return (w if lt.width == 64 else builder.trunc(w, lt)), pos + 1
    if isinstance(ty, types.Float):
        d = builder.bitcast(w, ir.DoubleType())
        return (d if ty.bitwidth == 64 else builder.fptrunc(d, ir.FloatType())), pos + 1
    raise TypeError(f"cannot unpack a {ty}")


def unpacker(get_type):
    """An intrinsic ``unpack(address)`` returning the tuple packed at ``address`` (an intp), of the
    numba type ``get_type()`` (asked when a function that calls it is compiled)."""

    @intrinsic
    def unpack(typingctx, address):
        ty = get_type()

        def codegen(context, builder, sig, args):
            return _build(context, builder, ty, builder.inttoptr(args[0], _I64.as_pointer()), 0)[0]

        return ty(address), codegen

    return unpack


@intrinsic
def load_word(typingctx, address):
    """The int64 at ``address`` (a pointer field of a C struct, for example)."""

    def codegen(context, builder, sig, args):
        return builder.load(builder.inttoptr(args[0], _I64.as_pointer()))

    return types.int64(address), codegen


@intrinsic
def f64_view(typingctx, address, n):
    """The ``n`` doubles at ``address`` as a 1-D array (a view; numba's ``carray`` needs NRT)."""
    ty = types.Array(types.float64, 1, "C")

    def codegen(context, builder, sig, args):
        ary = make_array(ty)(context, builder)
        data = builder.inttoptr(args[0], ary.data.type)
        populate_array(ary, data=data, shape=[args[1]], strides=[context.get_constant(types.intp, 8)],
                       itemsize=context.get_constant(types.intp, 8), meminfo=None)  # fmt: skip
        return ary._getvalue()

    return ty(address, types.intp), codegen
