"""The one way the core compiles a function.

``nopython`` and cached on disk (numba's ``__pycache__`` beside the source
or, where that is read-only, its per-user cache; ``NUMBA_CACHE_DIR``
overrides both); ``nogil`` so that a campaign's kernel can run beside
MuJoCo's threads. No kernel allocates: every array is made in Python and
passed in, so numba's reference counting (NRT) is switched off. With it,
each array view and each array member of a NamedTuple passed between
kernels costs an atomic increment and decrement, which measured five times
the arithmetic of a control step (0.8 us against 0.15 us).
"""

from __future__ import annotations

import sys

from numba import njit

__all__ = ["kernel", "announce_compile"]

kernel = njit(cache=True, nogil=True, _nrt=False)


def _cached_on_disk(dispatcher) -> bool:
    """Whether numba's on-disk cache holds a valid compilation of ``dispatcher`` (private API:
    when it cannot tell, it answers True)."""
    try:
        return bool(dispatcher._cache._cache_file._load_index())
    except Exception:  # noqa: BLE001 - numba internals differ between versions
        return True


_announced = False


def announce_compile(*dispatchers) -> None:
    """Print one line on stderr before the first compilation of the core in this installation.

    Compiling takes some seconds (measured by ``python -m hexfail_mj.bench``);
    later processes load the machine code from numba's cache.
    """
    global _announced
    if _announced or all(d.signatures or _cached_on_disk(d) for d in dispatchers):
        return
    _announced = True
    sys.stderr.write("hexfail_mj: compiling the flight core once (about 10-20 s); later runs load it from the cache\n")
    sys.stderr.flush()
