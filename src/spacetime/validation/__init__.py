"""Check a solved articulated motion with MuJoCo, independently of Spacetime's own dynamics.

Reads only a ``Motion`` (motion.json) and the MJCF model it names; never imports the solver or CasADi.
Every check reads the motion's own ``times``: on a non-uniform grid the differences are the Newtonian
rows' non-uniform ones (``central``), replays and interpolation follow the sample times, and each interval
gets its own substeps; a grid uniform to rounding reads exactly as before (``spacings``).

One module per check:

- ``inverse``: at every interior sample, MuJoCo's inverse dynamics (``mj_inverse`` with contacts and
  constraints off, so passive forces are MuJoCo's) of (q, q', q'') -- the velocities and accelerations
  from central differences on the samples, rotations differenced with MuJoCo's own ``mj_differentiatePos``
  -- against what the motion says acts on the figure: actuator generalized forces plus J^T F of every
  contact force (MuJoCo's ``mj_jac``). The gap on unactuated dofs is the "net force from nowhere".
  A motion solved with ``discretization = "variational"`` is checked against its own discrete
  Euler-Lagrange rows instead, rebuilt from MuJoCo's mass matrix and ``mj_inverse``.
- ``replay``: ``replay``, forward simulation (``mj_step``, RK4, small timestep) of the motion's controls,
  linearly interpolated between samples (meaningful for contact-free motions); ``closed_loop``, the same
  with time-varying LQR feedback around the planned states, plus the open-loop amplification |Phi(T, 0)|
  that says whether the open-loop replay can be a verdict at all; ``flight_replays``, ``closed_loop`` over
  every flight phase of a motion with contacts.
- ``gait``: a step of a periodic gait (a ``heel_strike`` goal) walked several times in a row in MuJoCo,
  each step closed by MuJoCo's own plastic heel strike and the relabel, under one periodic TVLQR.
- ``energy``: the discrete work-energy balance on the samples (energy from nowhere, where, per interval).
- ``flight``: between the samples in flight. A cubic spline through q in each flight phase, mj_inverse at
  every interval's midpoint: the net force the continuous motion needs on the unactuated dofs, relative to
  the figure's weight, plus the COM's second difference against gravity.
- ``intervals``: one-interval replays in every phase. From the plan's state at t_i, MuJoCo integrates the
  plan's actuation and (in contact phases) its contact forces as external generalized forces to t_{i+1}
  and compares with q_{i+1}: the local error of the discretization, independent of the transcription's rows.
- ``actuators``: peak joint speed and power per actuator (MuJoCo's actuator forces for the planned ctrl),
  controls outside their ctrlrange, the floor's total normal force in weights, against the scene's limits.
- ``verdict``: ``judge(motion) -> Verdict``, every check's report, the findings worded, and the exit code.
"""

from .actuators import ActuatorReport, actuator_check
from .common import central, controls, discretization_of, model_of, one_sided, plan_velocities
from .energy import EnergyReport, energy_balance
from .flight import FLIGHT_FAIL, FLIGHT_WARN, FlightReport, flight_check
from .intervals import IntervalReport, interval_errors, interval_replays
from .inverse import InverseReport, inverse_check
from .replay import (CLOSED_LOOP_MAX_CORRECTION, CLOSED_LOOP_MAX_ERROR, FLIGHT_REPLAY_FAIL_CORRECTION,
                     FLIGHT_REPLAY_FAIL_ERROR, OPEN_LOOP_ILL_CONDITIONED, ClosedLoopReport, FlightReplay,
                     ReplayReport, closed_loop, flight_replays, replay)
from .verdict import EXIT_MISMATCH, EXIT_NOT_JUDGED, EXIT_OK, EXIT_UNPHYSICAL, Finding, Verdict, judge

__all__ = [
    "ActuatorReport", "actuator_check",
    "CLOSED_LOOP_MAX_CORRECTION", "CLOSED_LOOP_MAX_ERROR", "EXIT_MISMATCH", "EXIT_NOT_JUDGED", "EXIT_OK",
    "EXIT_UNPHYSICAL", "FLIGHT_FAIL", "FLIGHT_REPLAY_FAIL_CORRECTION",
    "FLIGHT_REPLAY_FAIL_ERROR", "FLIGHT_WARN", "OPEN_LOOP_ILL_CONDITIONED", "ClosedLoopReport", "EnergyReport",
    "Finding", "FlightReplay", "FlightReport", "IntervalReport", "InverseReport", "ReplayReport", "Verdict",
    "central", "closed_loop", "controls", "discretization_of", "energy_balance", "flight_check",
    "flight_replays", "interval_errors", "interval_replays", "inverse_check", "judge", "model_of", "one_sided",
    "plan_velocities", "replay",
]
