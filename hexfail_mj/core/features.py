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

from typing import NamedTuple

import numba
from numba import types
from numba.core import cgutils
from numba.core.typing import signature
from numba.extending import intrinsic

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


def when(feature: str, fn, otherwise=None):
    """A call of kernel ``fn`` for compiled code, made where the loop is compiled with ``feature``.

    ``when("residual", detect, False)(pl.features, *args)`` is ``detect(*args)`` in a loop compiled
    with the residual detector; in one without, numba types and lowers none of ``detect``. The caller
    guards the call with the run-time condition as before (the detector on for this run): ``features``
    only decides what is compiled, and a loop that reaches a part it lacks (a ``Plant.features`` not
    from :func:`features_for`) raises RuntimeError rather than fly without it. ``otherwise``: the value
    that typing sees there, of the type ``fn`` returns.

    A numba intrinsic: it compiles no function of its own in either case (a function per call site and
    loop, as a numba overload made them, was 0.4-0.9 s of a first flight's compile), and emits the call
    of ``fn``, or the raise and ``otherwise``.
    """
    index = Features._fields.index(feature)
    message = f"{fn.__name__}: this flight loop is compiled without {feature} (hexfail_mj.core.features)"
    left_out = types.none if otherwise is None else numba.typeof(otherwise)

    def call(typingctx, features, *args):
        if isinstance(features.types[index], types.NoneType):

            def left(context, builder, sig, llargs):
                with builder.if_then(cgutils.true_bit):  # reached: the loop lacks the part it needs
                    context.call_conv.return_user_exc(builder, RuntimeError, (message,))
                return context.get_dummy_value() if otherwise is None else context.get_constant(left_out, otherwise)

            return signature(left_out, features, types.StarArgTuple.from_types(args)), left
        fnty = types.Dispatcher(fn)
        inner = typingctx.resolve_function_type(fnty, tuple(types.unliteral(a) for a in args), {})

        def compiled_in(context, builder, sig, llargs):
            given = cgutils.unpack_tuple(builder, llargs[1], len(args))  # numba passes *args as one tuple
            values = [context.cast(builder, v, t, u) for v, t, u in zip(given, args, inner.args, strict=True)]
            return context.get_function(fnty, inner)(builder, values)

        return signature(inner.return_type, features, types.StarArgTuple.from_types(args)), compiled_in

    call.__name__ = call.__qualname__ = f"{fn.__name__}_when_{feature}"
    call.__module__ = fn.__module__
    return intrinsic(call)


def features_for(kind: int, residual: bool, sensors: bool, turbulence: bool) -> Features:
    """The loop a flight flies: :data:`PAPER_FLIGHT` when it needs none of the optional parts (controller
    ``kind`` neither INDI nor PX4, no run watched by the residual detector, no sensor model, no
    turbulence), else :data:`EVERY_FEATURE`."""
    from .controllers import INDI, PX4

    needs = kind in (INDI, PX4) or residual or sensors or turbulence
    return EVERY_FEATURE if needs else PAPER_FLIGHT
