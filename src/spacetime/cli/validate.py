"""``spacetime validate``: prints ``spacetime.validation.judge``'s verdict on a solved motion and exits with its code."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.markup import escape

from .common import _motion, app, err, out


@app.command()
def validate(
    out_dir: Path = typer.Argument(..., help="A solve's output folder (or its motion.json)."),
    tol: float = typer.Option(1e-6, help="Largest acceptable relative gap to MuJoCo's inverse dynamics."),
) -> None:
    """Check a solved articulated motion with MuJoCo, independently of Spacetime's dynamics.

    mj_inverse at every sample against actuation + contact forces, the net force on unactuated dofs;
    one-interval replays in every phase (MuJoCo integrates each interval from the plan's state with the
    plan's actuation and contact forces: local errors summed over the motion at most the scene's [time]
    tolerance, default 0.05 rad, translations in units of the figure's length); for contact-free motions,
    forward replays of the controls (open loop, judged when MuJoCo's linearization amplifies errors by at
    most 100, against the local errors so amplified; closed loop with time-varying LQR feedback, feedback
    RMS at most 0.1 x feedforward, final error at most 0.05); for motions with contacts, the closed-loop
    replay of every flight phase; the work-energy balance against the motion's energy scale; between the
    samples in flight, the net force a spline through q needs on the root, and the COM against gravity;
    MuJoCo's collision detection at every sample and 3 points inside every interval (penetration deeper
    than 1 mm between geoms MuJoCo would collide, the floor included, is a failure naming the bodies and time).
    The verdict is ``spacetime.validation.judge``'s. Exit 0 if physical, 3 if the dynamics disagree at the
    samples beyond TOL, 4 if they agree but the motion is not physical across or between the samples
    (docs/articulated.md, "Validation"), 2 if the motion is not an articulated one.
    """
    from ..validation import judge

    verdict = judge(_motion(out_dir), tol=tol)
    if verdict.refusal is not None:
        err.print(f"[bold red]error:[/] {escape(verdict.refusal)}", highlight=False)
    for line in verdict.lines():
        out.print(line, highlight=False, markup=False)
    if verdict.exit_code:
        raise typer.Exit(verdict.exit_code)


