"""The compiled flight core: one implementation of a control step, for every simulation.

Everything that happens per step of a flight lives here once, compiled with
numba (``nopython``, cached on disk), and serves the single MuJoCo flight
(:func:`hexfail_mj.sim.flight.fly`), every run of a campaign in MuJoCo's
batch (:mod:`hexfail_mj.sim.batch`) and the closed loop on the paper's
EOM (:func:`hexfail_mj.analysis.simulate.simulate_nonlinear`):

* :mod:`.state`: MuJoCo's free-joint state to the paper's state (NED/FRD);
* :mod:`.paper_controller`: the paper's controller (Figure 4), as arrays, and
  the LQR outer loop every controller shares;
* :mod:`.controllers`: the dispatch on the controller's kind (the paper's
  allocation, PX4's, or a command set from Python); :mod:`.px4_mixer`: PX4's
  sequential desaturation;
* :mod:`.plant`: the physics MuJoCo does not model (Eq 8-9, 15-16, motor lag,
  a body disturbance torque);
* :mod:`.step`: one control step of one run: failure events, controller,
  plant terms;
* :mod:`.loops`: the one loop around libmujoco's ``mj_step``, for a whole
  flight, a span of one, or a campaign's run; :mod:`.batch_span`: that loop
  as the function MuJoCo's batch calls for each run (:mod:`.packing`: its
  arguments as one block of words);
* :mod:`.reduce`: the flight metrics as running reductions.

numba is a dependency for this package alone: the per-step work is a few
hundred floating-point operations, which Python's interpreter (or numpy's
per-call dispatch) makes cost more than MuJoCo's own step.
"""
