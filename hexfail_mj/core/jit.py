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

from numba import njit

__all__ = ["kernel"]

kernel = njit(cache=True, nogil=True, _nrt=False)
