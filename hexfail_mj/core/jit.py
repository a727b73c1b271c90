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

Compile time (``python -m hexfail_mj.bench``, ``compile_s``; ``make install``
compiles into the cache beforehand, :mod:`hexfail_mj.precompile`) goes with
the amount of code numba lowers and LLVM optimises, and five things
multiplied it: every kernel's CPython wrapper, which unboxes each array of a
NamedTuple argument (kernels called only from compiled code now have none:
``kernel(python=True)`` marks the entry points); numba's specialisation of a
callee on each constant argument (``run_span(0, ...)`` and ``run_span(i, ...)``
were two compilations of the whole loop; :class:`_Kernel` types calls by the
arguments' types); and one entry point per kind of flight (``fly_loop`` and
``fly_span`` each linked and compiled the whole loop again: they are Python
functions around :func:`~hexfail_mj.core.loops.run_span` now); numba's
inlining in its IR, which copies the variable scope once per block of every
inlined call (LLVM inlines them now, see :func:`kernel`); and every optional
part of the control step compiled into every flight (:mod:`.features`: the
paper's flight is a loop of its own). A second process compiles the loop's
last kernels while the first types the control step (:mod:`.beside`); two
processes never compile one kernel at once (:func:`kernel_lock`).
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import os
import sys
import types
from pathlib import Path

import numba
from numba.core import sigutils
from numba.core import types as nbtypes
from numba.core.compiler_lock import global_compiler_lock
from numba.core.target_extension import resolve_dispatcher_from_str

from . import beside as second_process

__all__ = ["kernel", "announce_compile", "entry_point", "kernel_lock", "CACHE_DIR"]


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


def _lock_path(dispatcher) -> str:
    """The lock file of ``dispatcher``'s compilations (one per kernel, in :data:`CACHE_DIR`'s ``locks``)."""
    fn = dispatcher.py_func
    return os.path.join(CACHE_DIR, "locks", f"{fn.__module__}.{fn.__qualname__}")


@contextlib.contextmanager
def kernel_lock(dispatcher):
    """Hold the exclusive lock of ``dispatcher``'s compilations in :data:`CACHE_DIR` (``flock``) while it
    compiles (or loads from the cache) one signature; the caller holds numba's compiler lock (one thread
    at a time).

    Two processes that compile the same kernel at once (the tests on two
    cores, a cluster's workers, :mod:`.beside`) would otherwise race in
    numba's cache: each reads the kernel's index, adds its own signature
    under the same data file name and writes both back, so the index can lose
    an entry or name the other process's machine code for its signature. With
    the lock the second process waits, then loads what the first compiled.
    One lock per kernel, so that two processes compile different kernels at
    once; each takes the locks of a kernel and then of its callees (a caller
    compiles its callees while it is typed), and calls form no cycle, so no
    two processes wait for each other. Without a writable cache folder there
    is nothing to protect: no lock.
    """
    try:
        os.makedirs(os.path.join(CACHE_DIR, "locks"), exist_ok=True)
        fd = os.open(_lock_path(dispatcher), os.O_RDWR | os.O_CREAT, 0o666)
    except OSError:
        fd = None
    if fd is not None:
        fcntl.flock(fd, fcntl.LOCK_EX)
    try:
        yield
    finally:
        if fd is not None:
            os.close(fd)  # releases the flock


class _Kernel(resolve_dispatcher_from_str("cpu")):
    """numba's CPU dispatcher, compiling one specialization per argument types, not per constant.

    numba types a constant argument of a call from compiled code as a literal
    (``Literal[int](0)``) and compiles the callee once for each such value:
    ``run_span(0, ...)`` from ``fly`` and ``run_span(i, ...)`` from a campaign were two compilations
    of the whole loop, and ``desaturate`` five. Here a call is typed by the arguments'
    ordinary types; LLVM still sees the constants once the callee is inlined.
    """

    def get_call_template(self, args, kws):
        args = tuple(nbtypes.unliteral(a) for a in args)
        kws = {k: nbtypes.unliteral(v) for k, v in kws.items()}
        return super().get_call_template(args, kws)

    def compile(self, sig):
        """numba's ``compile``; a signature new to this process is compiled (or loaded from the cache)
        holding its :func:`kernel_lock`; for an entry point compiled with ``beside``, with a second
        process compiling some of its callees at the same time (:mod:`.beside`)."""
        args, _ = sigutils.normalize_signature(sig)
        if tuple(args) in self.overloads:
            return super().compile(sig)
        with global_compiler_lock, kernel_lock(self):
            helper = None
            if self._beside is not None and not _cached_on_disk(self, args=tuple(args)):
                helper = second_process.start(self._beside(tuple(args)))
            try:
                entry = super().compile(sig)
            finally:
                second_process.finish(helper)
            if self._always_inline:
                _mark_always_inline(self.overloads[tuple(args)])
            return entry


def _mark_always_inline(cres) -> None:
    """Mark the LLVM function of a compiled kernel ``alwaysinline`` in the module its callers link."""
    module = cres.library._get_module_for_linking()
    module.get_function(cres.fndesc.mangled_name).add_function_attribute("alwaysinline")


def _compile(fn, inline: bool, wrappers: bool, cls=None, c: bool = False, beside=None):
    """numba's dispatcher of ``fn`` (what ``njit(cache=True, ...)`` makes), cached in :data:`CACHE_DIR`;
    ``wrappers=False``: without the CPython wrapper (it can then be called from compiled code only);
    ``c=True``: with the C wrapper too (for a caller in C)."""
    options = dict(nopython=True, nogil=True, _nrt=False, boundscheck=None)
    options["inline"] = "never"
    if not wrappers:
        options.update(no_cpython_wrapper=True)
    if not c:
        options.update(no_cfunc_wrapper=True)
    saved = numba.config.CACHE_DIR
    numba.config.CACHE_DIR = CACHE_DIR  # read once, when the dispatcher's cache is made
    try:
        disp = (cls or _Kernel)(py_func=fn, locals={}, targetoptions=options)
        disp._always_inline = inline
        disp._beside = beside
        disp.enable_caching()
    finally:
        numba.config.CACHE_DIR = saved
    return disp


class _Internal(_Kernel):
    """A kernel compiled without the CPython and C wrappers, for compiled callers (see :func:`kernel`).

    A call from Python goes to a second dispatcher of the same function with
    the wrappers (compiled, and cached under another name, on its first call):
    the machine code made for compiled callers has no entry point Python
    could call.
    """

    def __call__(self, *args, **kwargs):
        return self.from_python()(*args, **kwargs)

    def from_python(self):
        """The dispatcher of this kernel for calls from Python (made on the first call)."""
        twin = self.__dict__.get("_from_python")
        if twin is None:
            fn = self.py_func
            clone = types.FunctionType(fn.__code__, fn.__globals__, fn.__name__, fn.__defaults__, fn.__closure__)
            clone.__qualname__ = fn.__qualname__ + "__from_python"  # its own cache files
            clone.__module__, clone.__doc__ = fn.__module__, fn.__doc__
            twin = self.__dict__["_from_python"] = _compile(clone, inline=False, wrappers=True)
        return twin


def kernel(fn=None, *, inline: bool = False, python: bool = False, c: bool = False, beside=None):
    """Compile ``fn`` as a core kernel: nopython, nogil, no NRT, cached in :data:`CACHE_DIR`.

    ``inline=True`` (``@kernel(inline=True)``) has LLVM inline it into its callers (its function is
    marked ``alwaysinline`` in the code they link), for a kernel that takes
    :class:`~hexfail_mj.core.step.Runs`: numba passes a NamedTuple of arrays as every array's fields
    one by one, so a call with the whole Runs (some 60 arrays) costs more than a control step's
    arithmetic. numba's own inlining (``inline="always"``) gave the same machine code at a far
    higher compile time: it copies the callee's IR for each call, and its ``copy.deepcopy`` of each
    block copies the whole variable scope again (the blocks do not share a memo), so that the copies
    of the inlined control step took a third of a first flight's compile (33 s of 100 s under
    cProfile; the first flight 51 s before, 37 s after, on the same machine).

    ``python=True`` marks an entry point, a kernel the package calls from Python (or, as
    :func:`~hexfail_mj.core.batch_span.batch_span`, from C): it is compiled with numba's CPython wrapper
    (and its C wrapper with ``c=True``). Every other kernel is compiled without them, because compiled
    code calls it natively: the CPython wrapper of a kernel that takes
    :class:`~hexfail_mj.core.step.Runs` unboxes its ~60 arrays one by one, and making and compiling
    these wrappers was about a third of the core's compile time (``python -m hexfail_mj.bench``,
    ``compile_s``). Such a kernel still works from Python (tests call many): that call compiles a copy
    with the CPython wrapper.

    ``c=True`` (with ``python=True``) adds numba's C wrapper, for an entry point called from C
    (:func:`~hexfail_mj.core.batch_span.batch_span`, by MuJoCo's batch): only it needs one, and the C
    wrapper of :func:`~hexfail_mj.core.loops.run_span`, which takes every field of its NamedTuples as an
    argument, cost 5-10 % of a first flight's compile (29.9 s of CPU against 31.4 s, measured alone).

    ``beside`` (with ``python=True``): a function of the argument types the entry point is compiled for
    that returns ``[(kernel, argument types), ...]``, callees that a second process compiles into the
    cache while this one compiles the entry point (:mod:`.beside`).
    """
    if fn is None:
        return lambda f: kernel(f, inline=inline, python=python, c=c, beside=beside)
    return _compile(fn, inline, wrappers=python, cls=None if python else _Internal, c=c, beside=beside)


def _cached_on_disk(dispatcher, like=None, args=None) -> bool:
    """Whether numba's on-disk cache holds a valid compilation of ``dispatcher`` (private API:
    when it cannot tell, it answers True); ``like``: one whose arguments include a value of
    ``like``'s numba type; ``args``: one for exactly these argument types."""
    try:
        index = dispatcher._cache._cache_file._load_index()
    except Exception:  # noqa: BLE001 - numba internals differ between versions
        return True
    signatures = [tuple(key[0]) for key in index]
    if args is not None:
        return tuple(args) in signatures
    if like is None:
        return bool(signatures)
    ty = numba.typeof(like)
    return any(ty in sig for sig in signatures)


def _compiled(dispatcher, like=None) -> bool:
    """Whether ``dispatcher`` has a compilation (for arguments that include ``like``'s type) in this
    process or in the cache."""
    if like is None:
        return bool(dispatcher.signatures) or _cached_on_disk(dispatcher)
    ty = numba.typeof(like)
    return any(ty in sig for sig in dispatcher.signatures) or _cached_on_disk(dispatcher, like)


_announced = False


def announce_compile(dispatcher, like=None) -> None:
    """Print one line on stderr before the first compilation of the core in this installation.

    ``like``: an argument whose numba type the compilation must have been made for (the flight's
    ``Plant``: :mod:`.features` makes two compilations of the loop). Compiling takes some seconds
    (measured by ``python -m hexfail_mj.bench``); later processes load the machine code from numba's
    cache.
    """
    global _announced
    if _announced or _compiled(dispatcher, like):
        return
    _announced = True
    sys.stderr.write(
        "hexfail_mj: compiling the flight core once (10-20 s; make install does it beforehand); "
        "later runs load it from the cache\n"
    )
    sys.stderr.flush()


def entry_point(dispatcher, *args):
    """The compiled ``dispatcher`` for the types of ``args``, to call without numba's type dispatch.

    A kernel called thousands of times with the same (NamedTuple and array)
    arguments, as the campaign's step is, spends about 5 us per call in
    numba's dispatcher resolving their types, against 0.7 us for the compiled
    entry point itself (``Dispatcher.compile`` returns it). The caller must
    keep passing arguments of exactly these types.
    """
    if isinstance(dispatcher, _Internal):
        dispatcher = dispatcher.from_python()
    return dispatcher.compile(tuple(numba.typeof(a) for a in args))
