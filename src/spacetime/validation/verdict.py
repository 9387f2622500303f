"""The verdict on a solved articulated motion: every check's report, the findings worded, and the exit code.

``judge(motion)`` runs the checks of this package and returns a ``Verdict``; ``spacetime validate`` only
prints it. Exit codes: 0 physical; 2 not judged (not an articulated motion: ``Verdict.refusal`` says why); 3 MuJoCo's inverse dynamics disagrees with the motion's forces at the
samples (relative gap above ``tol``: a mismatch); 4 the dynamics agree at the samples but the motion is not
physical between or across them (a replay MuJoCo cannot fly, a flight needing force from nowhere between
the samples, one-interval replays whose local errors exceed the tolerance, energy from nowhere, or
geoms interpenetrating by more than 1 mm by MuJoCo's collision detection, or a joint speed, power or floor
force beyond the scene's ``motor`` / ``floor_force`` limits). A mismatch (3) takes precedence over 4.

Thresholds are scaled by the figure and the motion:

- one-interval replays (``intervals``): the local errors, rotations in rad and translations in units of the
  figure's length L, add up over the whole motion to at most ``tolerance`` (default
  ``intervals.DEFAULT_TOLERANCE``, or the scene's ``[time] tolerance``);
- the open-loop replay of a contact-free motion (judged when MuJoCo's linearization along the plan
  amplifies by at most ``OPEN_LOOP_ILL_CONDITIONED``): its final error may be what those local errors,
  amplified by |Phi(T, 0)|, explain, and at least ``CLOSED_LOOP_MAX_ERROR``;
- the work-energy balance: the sum over intervals of |dE - dW| against the motion's energy scale
  max(energy span, m g L): a warning above ``ENERGY_WARN`` of it, an error above ``ENERGY_FAIL``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..motion import Motion, spacings
from .actuators import ActuatorReport, actuator_check
from .energy import EnergyReport, energy_balance
from .flight import FLIGHT_FAIL, FLIGHT_WARN, FlightReport, flight_check
from .gait import GaitReport, gait_cycles
from .intervals import DEFAULT_TOLERANCE, IntervalReport, interval_replays
from .inverse import InverseReport, inverse_check
from .replay import (CLOSED_LOOP_MAX_CORRECTION, CLOSED_LOOP_MAX_ERROR, OPEN_LOOP_ILL_CONDITIONED, ClosedLoopReport,
                     FlightReplay, ReplayReport, closed_loop, flight_replays, replay)

EXIT_OK = 0
EXIT_NOT_JUDGED = 2
EXIT_MISMATCH = 3
EXIT_UNPHYSICAL = 4

#: Work-energy balance: sum over intervals of |dE - dW| relative to max(energy span, m g L) above which the
#: verdict warns ...
ENERGY_WARN = 0.1
#: ... and above which the motion is energy from nowhere (exit 4): more than the motion's whole energy scale.
ENERGY_FAIL = 1.0


@dataclass
class Finding:
    """One line of the verdict: which check, how serious, and what it says."""
    check: str       # "inverse", "basis", "replay", "closed-loop", "gait", "flight-replay", "energy", "between-samples",
                     # "com", "intervals", "collisions", "actuators", "verdict"
    severity: str    # "info" (a measurement), "warning" (does not change the exit code) or "error"
    text: str
    exit_code: int = EXIT_OK  # the exit code an error asks for (EXIT_MISMATCH or EXIT_UNPHYSICAL)


@dataclass
class Verdict:
    """Every check's report, the findings in the order they are printed, and the exit code. A motion that
    cannot be judged has no reports and a ``refusal`` (exit 2)."""
    inverse: InverseReport | None
    replays: list[ReplayReport] = field(default_factory=list)   # open loop from t = h and from t = 0
    closed_loop: ClosedLoopReport | None = None                 # contact-free motions
    flights: list[FlightReplay] = field(default_factory=list)   # motions with contacts
    energy: EnergyReport | None = None
    flight: FlightReport | None = None
    intervals: IntervalReport | None = None
    collisions: Any = None          # ``validation.collisions.CollisionReport``
    actuators: ActuatorReport | None = None
    gait: GaitReport | None = None  # a step of a periodic gait (heel_strike): several in a row
    tolerance: float = DEFAULT_TOLERANCE
    findings: list[Finding] = field(default_factory=list)
    refusal: str | None = None      # why the motion was not judged (exit 2)

    @property
    def exit_code(self) -> int:
        if self.refusal is not None:
            return EXIT_NOT_JUDGED
        codes = [f.exit_code for f in self.findings if f.severity == "error"]
        if EXIT_MISMATCH in codes:
            return EXIT_MISMATCH
        return EXIT_UNPHYSICAL if EXIT_UNPHYSICAL in codes else EXIT_OK

    @property
    def ok(self) -> bool:
        return self.exit_code == EXIT_OK

    @property
    def warnings(self) -> list[Finding]:
        return [f for f in self.findings if f.severity == "warning"]

    @property
    def errors(self) -> list[Finding]:
        return [f for f in self.findings if f.severity == "error"]

    def lines(self) -> list[str]:
        """The verdict as text, one finding a line (what ``spacetime validate`` prints)."""
        return [f.text for f in self.findings]


def weak_newton_basis(motion: Motion) -> str | None:
    """The forces' basis of a motion whose Newtonian rows were weak (bspline, wavelet forces), else None."""
    forces = ((motion.basis or {}).get("forces") or {}).get("type")
    return None if forces in (None, "samples", "derived") else forces


def finer_samples_hint(motion: Motion) -> str:
    """What to solve with for a finer grid: twice the intervals (uniform), or with a refined grid twice the
    base grid's intervals and the same refinement, which ``--samples`` cannot say (it drops it)."""
    time = (getattr(motion, "scene", None) or {}).get("time") or {}
    if time.get("refine") and isinstance(time.get("samples"), int):
        return (f"samples = {2 * (time['samples'] - 1) + 1} in the scene's [time], or a larger refine factor "
                f"where the motion is fast")
    return f"--samples {2 * (len(motion.times) - 1) + 1}"


def tolerance_of(motion: Motion) -> float:
    """The local-error budget a motion is judged by: its scene's ``[time] tolerance``, else the default."""
    time = (motion.scene.get("time") if isinstance(motion.scene, dict) else None) or {}
    tol = time.get("tolerance") if isinstance(time, dict) else None
    return float(tol) if isinstance(tol, (int, float)) and not isinstance(tol, bool) and tol > 0 \
        else DEFAULT_TOLERANCE


def open_loop_allowed(cl: ClosedLoopReport, iv: IntervalReport | None) -> float:
    """The open-loop final error a contact-free motion may have: the local errors of its one-interval
    replays (their norms summed over the intervals, rad or m) amplified by MuJoCo's |Phi(T, 0)|, and at
    least ``CLOSED_LOOP_MAX_ERROR``."""
    if iv is None or not iv.error.size:
        return CLOSED_LOOP_MAX_ERROR
    local = float(np.linalg.norm(iv.error, axis=1).sum())
    return max(CLOSED_LOOP_MAX_ERROR, max(cl.amplification, 1.0) * local)


def _collisions(motion: Motion):
    """MuJoCo's collision check along the motion (``validation.collisions``)."""
    from .collisions import collision_check

    return collision_check(motion)


def judge(motion: Motion, tol: float = 1e-6, tolerance: float | None = None) -> Verdict:
    """Run every check on an articulated motion and word the verdict. ``tol``: the largest acceptable
    relative gap to MuJoCo's inverse dynamics (exit 3 above it); ``tolerance``: the local-error budget of
    the one-interval replays (rad, translations in m / L; default: the scene's ``[time] tolerance``, else
    ``intervals.DEFAULT_TOLERANCE``). A motion that is not an articulated (MJCF) one is not judged: its
    verdict has a ``refusal`` and exit code 2."""
    if motion.articulated is None:
        return Verdict(None, refusal="not an articulated (mjcf) motion: nothing for MuJoCo to check")
    tolerance = tolerance_of(motion) if tolerance is None else float(tolerance)
    r = inverse_check(motion)
    v = Verdict(r, tolerance=tolerance)

    def say(check: str, text: str, severity: str = "info", code: int = EXIT_OK) -> None:
        v.findings.append(Finding(check, severity, text, code if severity == "error" else EXIT_OK))

    say("inverse", f"inverse dynamics  max |mj_inverse - applied| = {r.max_abs:.3e} (relative {r.max_rel:.3e}) "
                   f"at t = {r.worst_time:g} s")
    say("inverse", f"unactuated dofs   max net force from nowhere = {r.max_unactuated:.3e}")
    weak = weak_newton_basis(motion)
    if weak:
        pw = (motion.basis or {}).get("pointwise_newton_residual")
        say("basis", f"                  the forces are in the {weak} basis: the solve held Newton's laws on "
                     f"average over its functions, not at every sample"
                     + (f" (pointwise residual up to {pw:.3g})" if pw is not None else "")
                     + "; a motion that holds them at every sample needs its forces on the samples (and, on a "
                     "figure with DOFs no force drives, its DOFs too: the samples basis)")
    iv = interval_replays(motion)
    v.intervals = iv
    if not motion.contacts:
        cl = closed_loop(motion)
        v.closed_loop = cl
        for k, label in ((1, "from t = h"), (0, "from t = 0")):
            rp = replay(motion, from_sample=k)      # the last one (from t = 0, to T) is the one judged
            v.replays.append(rp)
            say("replay", f"open-loop replay {label}: max drift {rp.max_drift:.3e}, final state error "
                          f"{rp.final_error:.3e}, final velocity error {rp.final_velocity:.3e} "
                          f"(mj_step RK4, dt {rp.timestep:g} s)")
        if cl.amplification > OPEN_LOOP_ILL_CONDITIONED:
            say("replay", f"open-loop replay: not a verdict -- the motion amplifies state errors by |Phi(T,0)| = "
                          f"{cl.amplification:.3g} (MuJoCo's linearization along the plan), so discretization "
                          f"error alone moves the open-loop end")
        else:
            allowed = open_loop_allowed(cl, iv)
            good = rp.final_error <= allowed
            say("replay", f"open-loop replay: {'ok' if good else 'FAILED'} (|Phi(T,0)| = {cl.amplification:.3g}, "
                          f"final error {rp.final_error:.3g} vs {allowed:.3g}: the one-interval replays' local "
                          f"errors amplified by |Phi|, at least {CLOSED_LOOP_MAX_ERROR:g})",
                severity="info" if good else "error", code=EXIT_UNPHYSICAL)
        say("closed-loop", f"closed-loop replay (feedforward + time-varying LQR from mjd_transitionFD): final state "
                           f"error {cl.final_error:.3e}, final velocity error {cl.final_velocity:.3e}, max drift "
                           f"{cl.max_drift:.3e}; feedback RMS {cl.correction_ratio:.3g} x feedforward RMS (max "
                           f"{cl.correction_max:.3g} vs {cl.feedforward_max:.3g})")
        say("closed-loop", f"closed-loop replay: {'ok' if cl.ok else 'FAILED'} (rules: feedback RMS <= "
                           f"{CLOSED_LOOP_MAX_CORRECTION:g} x feedforward, final error <= {CLOSED_LOOP_MAX_ERROR:g})",
            severity="info" if cl.ok else "error", code=EXIT_UNPHYSICAL)
        ga = gait_cycles(motion)
        v.gait = ga
        if ga is not None:
            say("gait", f"gait cycles       {ga.cycles} steps in a row in MuJoCo, each through its plastic heel "
                        f"strike (mj_fullM, mj_jac of the released figure) and the relabel, under the same periodic "
                        f"TVLQR: end-of-step error {', '.join(f'{e:.3g}' for e in ga.final_errors)}; after each "
                        f"strike {max(ga.step_errors):.3g} from the plan's start at most; feedback RMS "
                        f"{ga.correction_ratio:.3g} x feedforward; vertical impulse {min(ga.impulses):.3g} N s at least")
            say("gait", f"gait cycles: {'ok' if ga.ok else 'FAILED'} (rules: feedback RMS <= "
                        f"{CLOSED_LOOP_MAX_CORRECTION:g} x feedforward, every step's end error <= "
                        f"{CLOSED_LOOP_MAX_ERROR:g}, the floor pushes at every strike)",
                severity="info" if ga.ok else "error", code=EXIT_UNPHYSICAL)
    else:
        for fr in flight_replays(motion):
            v.flights.append(fr)
            c = fr.report
            say("flight-replay",
                f"flight replay     t = {motion.times[fr.first]:.4g}..{motion.times[fr.last]:.4g} s (MuJoCo, contacts "
                f"off, feedforward + TVLQR): max drift {c.max_drift:.3g}, final state error {c.final_error:.3g}, "
                f"feedback RMS {c.correction_ratio:.3g} x feedforward; open-loop |Phi| {c.amplification:.3g}: "
                + {"ok": "ok", "under-resolved": "under-resolved (warning)",
                   "unphysical": "ERROR: MuJoCo cannot fly this flight"}[fr.verdict],
                severity={"ok": "info", "under-resolved": "warning", "unphysical": "error"}[fr.verdict],
                code=EXIT_UNPHYSICAL)
    _interval_findings(motion, iv, tolerance, say)
    en = energy_balance(motion)
    v.energy = en
    rel = en.relative
    sev = "error" if rel > ENERGY_FAIL else "warning" if rel > ENERGY_WARN else "info"
    say("energy", f"work-energy       worst |dE - dW| over one interval {en.worst_step:.3g} J at t = "
                  f"{en.worst_time:.4g} s (energies span {en.scale:.3g} J), net {en.net:.3g} J; summed over the "
                  f"intervals {en.total:.3g} J = {rel:.3g} x the energy scale "
                  f"{max(en.scale, en.weight_length):.3g} J"
                  + {"info": "", "warning": f" (warning: above {ENERGY_WARN:g})",
                     "error": f" (ERROR: above {ENERGY_FAIL:g}: energy from nowhere)"}[sev],
        severity=sev, code=EXIT_UNPHYSICAL)
    fl = flight_check(motion)
    v.flight = fl
    if fl.intervals:
        say("between-samples", f"between samples   root force at flight midpoints up to {fl.max_force:.3g} N "
                               f"({fl.max_force / fl.weight:.3g} x weight {fl.weight:.3g} N), torque up to "
                               f"{fl.max_torque:.3g} N m; worst {fl.max_rel:.3g} x weight at t = {fl.worst_time:.4g} s; "
                               f"{fl.flagged} of {fl.intervals} intervals above {FLIGHT_WARN:g} x weight")
        spans = fl.flagged_spans()
        if spans:
            say("between-samples", "                  flagged at t = "
                + ", ".join(f"{a:.4g}" if a == b else f"{a:.4g}..{b:.4g}" for a, b in spans) + " s")
    if fl.com_samples:
        say("com", f"COM in flight     |COM second difference - g| up to {fl.com_error:.3g} m/s^2 "
                   f"({fl.com_error / fl.gravity:.3g} g) at t = {fl.com_worst_time:.4g} s")
    if not fl.intervals:
        say("between-samples", "between samples   no flight interval (contact throughout, or too few samples): "
                               "not checked")
    elif fl.verdict == "ok":
        say("between-samples", f"between samples: ok (root force below {FLIGHT_WARN:g} x weight in flight)")
    else:
        say("between-samples",
            f"between samples: root force up to {fl.max_force:.3g} N ({fl.max_force / fl.weight:.3g} x weight; "
            f"worst of force and torque {fl.max_rel:.3g} x weight) in flight -- "
            + (f"the {weak} basis is too coarse for the motion (more functions, or forces on the samples)"
               if weak else f"the motion is under-resolved; solve with more samples "
                            f"(e.g. {finer_samples_hint(motion)})")
            + (f" (ERROR: above {FLIGHT_FAIL:g} x weight)" if fl.verdict == "unphysical" else " (warning)"),
            severity="error" if fl.verdict == "unphysical" else "warning", code=EXIT_UNPHYSICAL)
    # -- collisions (validation.collisions) ----------------------------------------------------------------
    co = _collisions(motion)
    v.collisions = co
    say("collisions", co.summary(), severity="info" if co.ok else "error", code=EXIT_UNPHYSICAL)
    # -- actuators and floor force (validation.actuators) -----------------------------------------------------
    ac = actuator_check(motion)
    v.actuators = ac
    say("actuators", "actuators         peak joint speed " + ", ".join(f"{k} {x:.3g}" for k, x in ac.speed.items())
        + " rad/s; peak power " + ", ".join(f"{k} {x:.3g}" for k, x in ac.power.items()) + " W"
        + (f"; floor force up to {ac.floor_weights:.3g} x weight" if ac.floor_weights is not None else ""))
    ctrl = [e for e in ac.exceeded if "ctrlrange" in e]
    limits = [e for e in ac.exceeded if "ctrlrange" not in e]
    if ctrl:
        say("actuators", "actuators: MuJoCo would clamp the planned controls (" + "; ".join(ctrl) + ")", "warning")
    if limits:
        say("actuators", "actuators: FAILED, the motion passes the scene's limits (" + "; ".join(limits) + ")",
            "error", EXIT_UNPHYSICAL)
    # -- the summary line --------------------------------------------------------------------------------------
    ok = r.max_rel <= tol
    if not ok:
        say("verdict", "MISMATCH", "error", EXIT_MISMATCH)
    elif any(f.check in ("replay", "closed-loop", "gait", "flight-replay") for f in v.errors):
        say("verdict", "FAILED: MuJoCo's inverse dynamics agrees at the samples, but its forward simulation does "
                       "not reproduce the motion from its actuation (replay above)")
    elif any(f.check == "between-samples" for f in v.errors):
        say("verdict", "FAILED: unphysical between the samples (above)")
    elif v.errors:
        say("verdict", "FAILED: " + ", ".join(dict.fromkeys(f.check for f in v.errors)) + " (above)")
    else:
        say("verdict", "ok")
    return v


def _interval_findings(motion: Motion, iv: IntervalReport, tolerance: float, say) -> None:
    if not iv.error.size:
        return
    e = iv.normalized
    k = iv.worst
    i = int(np.argmax(e))
    h = spacings(iv.times)
    over = iv.exceeding(tolerance)
    phase = lambda j: "stance" if iv.contact[j] else "free"  # noqa: E731
    say("intervals", f"one-interval replays (MuJoCo RK4 from each sample's planned state, the plan's forces): "
                     f"local errors sum to {iv.total:.3g} (rad; translations in m / L, L = {iv.length:.3g} m) over "
                     f"{len(e)} intervals; largest {e[i]:.3g} on {iv.worst_dof(i)} at t = {iv.times[i]:.4g} s "
                     f"({phase(i)}, step {h[i] * 1e3:.3g} ms), velocity error up to {iv.velocity_error.max():.3g}")
    if iv.contact.any() and (~iv.contact).any():
        say("intervals", f"                  largest in stance {e[iv.contact].max():.3g}, in free motion "
                         f"{e[~iv.contact].max():.3g}; {len(over)} of {len(e)} intervals above their share "
                         f"tolerance x h / T")
    if iv.total <= tolerance:
        say("intervals", f"one-interval replays: ok (sum {iv.total:.3g} <= tolerance {tolerance:g})")
    else:
        say("intervals", f"one-interval replays: local errors sum to {iv.total:.3g} > tolerance {tolerance:g} -- "
                         f"MuJoCo cannot reproduce the worst steps from their forces (worst per unit time at "
                         f"t = {iv.times[k]:.4g} s, {e[k]:.3g} on {iv.worst_dof(k)} over {h[k] * 1e3:.3g} ms); "
                         f"the motion is under-resolved: solve it with error control ([time] tolerance = "
                         f"{tolerance:g}, the default unless the scene says false) or more samples (ERROR)",
            "error", EXIT_UNPHYSICAL)
