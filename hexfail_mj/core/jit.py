"""The one way the core compiles a function.

``nopython`` and cached on disk, ``nogil`` so that compiled code never holds
the GIL (a campaign's loop runs on MuJoCo's batch threads, called from C).

The cache lives in ``$NUMBA_CACHE_DIR/hexfail_mj-<hash>`` (by default
``~/.cache/hexfail_mj/numba-<hash>``, or ``$XDG_CACHE_HOME``), where the hash
is that of the core's sources: numba checks only the timestamp of the file
that defines a function, not of the kernels it calls from other files, so a
cache beside the sources would keep machine code of a changed kernel. A
read-only installation is no obstacle. No kernel allocates: every array is made in Python and
passed in, so numba's reference counting (NRT) is switched off. With it,
each array view and each array member of a NamedTuple passed between
kernels costs an atomic increment and decrement, which measured five times
the arithmetic of a control step (0.8 us against 0.15 us). For the same reason
the kernels that take the whole :class:`~hexfail_mj.core.step.Runs` on the hot
path are inlined (``kernel(inline=True)``): an out-of-line call passes every
field of its ~60 arrays as arguments, which cost a campaign's step 0.4 us per
run (0.59 us per run and step against 0.17 us inlined, when a campaign's step
was one compiled call over all runs).
"""

from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path

import numba
from numba import njit

__all__ = ["kernel", "announce_compile", "entry_point", "CACHE_DIR"]


def _cache_dir() -> str:
    sources = sorted(Path(__file__).parent.glob("*.py"))
    digest = hashlib.sha256(b"".join(f.read_bytes() for f in sources) + numba.__version__.encode()).hexdigest()[:16]
    base = os.environ.get("NUMBA_CACHE_DIR")
    if base:
        return os.path.join(base, f"hexfail_mj-{digest}")
    xdg = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(xdg, "hexfail_mj", f"numba-{digest}")


#: Where the core's machine code is cached.
CACHE_DIR = _cache_dir()


def kernel(fn=None, *, inline: bool = False):
    """Compile ``fn`` as a core kernel: nopython, nogil, no NRT, cached in :data:`CACHE_DIR`.

    ``inline=True`` (``@kernel(inline=True)``) inlines it into its callers in numba's IR, for a
    kernel that takes :class:`~hexfail_mj.core.step.Runs`: numba passes a NamedTuple of arrays as
    every array's fields one by one, so a call with the whole Runs (some 60 arrays) costs more than
    a control step's arithmetic.
    """
    if fn is None:
        return lambda f: kernel(f, inline=inline)
    saved = numba.config.CACHE_DIR
    numba.config.CACHE_DIR = CACHE_DIR  # read once, when the dispatcher's cache is made
    try:
        return njit(cache=True, nogil=True, _nrt=False, inline="always" if inline else "never")(fn)
    finally:
        numba.config.CACHE_DIR = saved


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
    sys.stderr.write("hexfail_mj: compiling the flight core once (20-40 s); later runs load it from the cache\n")
    sys.stderr.flush()


def entry_point(dispatcher, *args):
    """The compiled ``dispatcher`` for the types of ``args``, to call without numba's type dispatch.

    A kernel called thousands of times with the same (NamedTuple and array)
    arguments, as the campaign's step is, spends about 5 us per call in
    numba's dispatcher resolving their types, against 0.7 us for the compiled
    entry point itself (``Dispatcher.compile`` returns it). The caller must
    keep passing arguments of exactly these types.
    """
    return dispatcher.compile(tuple(numba.typeof(a) for a in args))
