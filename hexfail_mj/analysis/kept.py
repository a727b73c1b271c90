"""Designs kept: the last results of a pure function of the vehicle, computed once.

A trim (Eq 24-29) and a gain (Section 5.1) are functions of the airframe and a
few numbers and matrices alone, and every flight, model, re-planned controller
and campaign asks for them again. :func:`kept` keeps the last results of such
a function: the airframe is a frozen (hashable) value, arrays are keyed by
their shape, type and bytes, and a kept result's arrays are read-only, so that
no caller can change what another is given. An error of the design (a set
without a trim, a pair without a gain) is kept too, and raised again each time.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np

__all__ = ["kept"]


@dataclasses.dataclass(frozen=True)
class _Array:
    """A hashable copy of an array argument."""

    shape: tuple
    dtype: str
    data: bytes

    def array(self) -> np.ndarray:
        return np.frombuffer(self.data, dtype=self.dtype).reshape(self.shape)  # read-only


def _key(value):
    if isinstance(value, np.ndarray):
        return _Array(value.shape, value.dtype.str, np.ascontiguousarray(value).tobytes())
    return value


def _value(key):
    return key.array() if isinstance(key, _Array) else key


def _freeze(result) -> None:
    """Make the arrays of a result (an array, or a dataclass holding arrays) read-only."""
    if isinstance(result, np.ndarray):
        result.flags.writeable = False
    elif dataclasses.is_dataclass(result):
        for f in dataclasses.fields(result):
            a = getattr(result, f.name)
            if isinstance(a, np.ndarray):
                a.flags.writeable = False


@dataclasses.dataclass(frozen=True)
class _Raised:
    error: Exception


def kept(maxsize: int, errors: tuple = ()):
    """Decorator: keep the last ``maxsize`` results of ``fn`` (its arguments hashable values or arrays);
    an error of a type in ``errors`` is kept and raised again (a new instance, the same message)."""

    def decorate(fn):
        @functools.lru_cache(maxsize=maxsize)
        def computed(args, kwargs):
            try:
                out = fn(*(_value(a) for a in args), **{k: _value(v) for k, v in kwargs})
            except errors as e:
                return _Raised(e)
            _freeze(out)
            return out

        @functools.wraps(fn)
        def call(*args, **kwargs):
            key = tuple(_key(a) for a in args), tuple(sorted((k, _key(v)) for k, v in kwargs.items()))
            try:
                hash(key)
            except TypeError:  # an argument that is neither a value nor an array (a list, a dict): computed
                return fn(*args, **kwargs)
            out = computed(*key)
            if isinstance(out, _Raised):
                raise type(out.error)(*out.error.args)
            return out

        call.cache_clear = computed.cache_clear
        return call

    return decorate
