"""Which optional parts of the control step a flight loop is compiled with.

The loop (:func:`~hexfail_mj.core.loops.run_span`) has parts that most
flights never run: INDI's and PX4's commands, the residual detector, the
sensor model and the Dryden turbulence. Compiled into every flight they were
about half of a first flight's compile (``python -m hexfail_mj.bench``: 33 s
with every part, 17.5 s for the paper's flight alone, on an idle 2-core
machine; docs/development.md, "The cold start"). The loop is therefore
compiled for a :class:`Features` value carried in ``Plant.features``: each
field is ``None`` (left out: :func:`when` types the call as a constant) or
``1`` (compiled in), so that each value is a numba type of its own and a
compilation of its own, each cached on its own.

There are two values: :data:`PAPER_FLIGHT` (the paper's management, or none,
or a Python controller; learning of failures from the oracle or never; the
true state; the landing, steady wind, lag and ground effect) and
:data:`EVERY_FEATURE`. A flight that needs any part flies the second, so that
two compilations serve every flight (``make install`` makes both), not one
per combination of parts. :func:`features_for` chooses from the flight's own
tables (:func:`hexfail_mj.sim.runs.with_features`), so a flight cannot fly a
loop that lacks a part it uses.
"""

from __future__ import annotations

import inspect
from typing import NamedTuple

import numpy as np
from numba import types
from numba.extending import overload

__all__ = ["Features", "PAPER_FLIGHT", "EVERY_FEATURE", "features_for", "when"]


class Features(NamedTuple):
    """The optional parts a loop is compiled with: ``None`` left out, ``1`` compiled in.

    indi : INDI's command (:func:`~hexfail_mj.core.indi.indi_command_at`); px4 : PX4's allocation
    (:func:`~hexfail_mj.core.controllers.px4_command_at`); residual : the residual detector and its IMU
    sample (:func:`~hexfail_mj.core.detector.detect`); sensors : the noisy IMU and the estimator
    (:func:`~hexfail_mj.core.sensors.sense`); turbulence : the Dryden gusts
    (:func:`~hexfail_mj.core.wind.gust_step`).
    """

    indi: object = None
    px4: object = None
    residual: object = None
    sensors: object = None
    turbulence: object = None


#: The paper's flight: none of the optional parts.
PAPER_FLIGHT = Features()
#: Every optional part compiled in.
EVERY_FEATURE = Features(*(1 for _ in Features._fields))

_OPTIONS = dict(no_cpython_wrapper=True, no_cfunc_wrapper=True, _nrt=False, nogil=True)


def when(feature: str, fn, otherwise=None):
    """A call of kernel ``fn`` for compiled code, made where the loop is compiled with ``feature``.

    ``when("residual", detect, False)(pl.features, *args)`` is ``detect(*args)`` in a loop compiled
    with the residual detector; in one without, numba types and lowers none of ``detect``. The caller
    guards the call with the run-time condition as before (the detector on for this run): ``features``
    only decides what is compiled, and a loop that reaches a part it lacks (a ``Plant.features`` not
    from :func:`features_for`) raises RuntimeError rather than fly without it. ``otherwise``: the value
    that typing sees there, of the type ``fn`` returns.
    """
    index = Features._fields.index(feature)
    # numba's inliner and overload typing take no *args: the stub, its typing and both implementations
    # spelt out with fn's parameters
    params = ", ".join(inspect.signature(fn.py_func).parameters)
    name = f"{fn.__name__}_when_{feature}"
    message = f"{fn.__name__}: this flight loop is compiled without {feature} (hexfail_mj.core.features)"
    scope = {"fn": fn, "otherwise": otherwise, "index": index, "NoneType": types.NoneType, "message": message}
    scope["REACHED"] = np.ones(1, dtype=np.bool_)  # a condition typing cannot fold: off returns otherwise's type
    exec(  # noqa: S102 - text made here from fn's parameter names
        f"def {name}(features, {params}):\n    raise TypeError('{name} is called from compiled code only')\n"
        f"def on(features, {params}):\n    return fn({params})\n"
        f"def off(features, {params}):\n    if REACHED[0]:\n        raise RuntimeError(message)\n"
        "    return otherwise\n"
        f"def select(features, {params}):\n    return off if isinstance(features.types[index], NoneType) else on\n",
        scope,
    )
    call = scope[name]
    call.__module__ = fn.__module__
    overload(call, inline="always", jit_options=_OPTIONS)(scope["select"])  # in numba's IR: a call or a constant
    return call


def features_for(kind: int, residual: bool, sensors: bool, turbulence: bool) -> Features:
    """The loop a flight flies: :data:`PAPER_FLIGHT` when it needs none of the optional parts (controller
    ``kind`` neither INDI nor PX4, no run watched by the residual detector, no sensor model, no
    turbulence), else :data:`EVERY_FEATURE`."""
    from .controllers import INDI, PX4

    needs = kind in (INDI, PX4) or residual or sensors or turbulence
    return EVERY_FEATURE if needs else PAPER_FLIGHT
