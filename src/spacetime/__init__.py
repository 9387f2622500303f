"""Spacetime: physically based motion by spacetime constraints optimization.

    import spacetime as st
    jet = st.Particle(mass=1.0, dim=2, gravity=(0, -9.81))
    problem = st.Problem(jet, duration=1.0, samples=101)
    problem.add(st.Position((0, 0)).at_start(), st.Position((1, 0)).at_end(),
                st.Velocity((0, 0)).at_start(), st.Velocity((0, 0)).at_end())
    problem.minimize(st.Effort("jet"))
    motion = st.solve(problem)

Articulated figures come from MJCF files (``st.Multibody("cartpole.xml")``) with their own terms
(``st.Pose``, ``st.Contact``, ``st.TorqueBound``, ...); a scene file is read by ``st.load_scene`` and solved,
with the command line's overrides if wanted, by ``st.run_scene(scene, st.Overrides(samples=41))``.
``st.judge(motion)`` checks an articulated motion with MuJoCo. A ``Motion`` prints as a one-line summary.

The names below are imported on first use (``st.solve`` loads CasADi and the solver then), so that
``import spacetime`` and the ``spacetime`` command start fast.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

#: public name -> the module (relative to this package) that defines it
_LAZY = {
    "Basis": ".basis",
    "Character": ".character", "ForceChannel": ".character", "Particle": ".character",
    "Multibody": ".character.multibody",
    "Editor": ".editor",
    "Scene": ".io.scene", "load_scene": ".io.scene",
    "Overrides": ".run", "run_scene": ".run",
    "Verdict": ".validation", "judge": ".validation",
    "SceneError": ".errors", "SpacetimeError": ".errors",
    "Motion": ".motion", "Violation": ".motion",
    "Problem": ".problem",
    "CompiledProblem": ".solver", "Iterate": ".solver", "SolverOptions": ".solver", "solve": ".solver",
    "Duration": ".terms", "Effort": ".terms", "ForceBound": ".terms", "KeepOut": ".terms", "Position": ".terms",
    "Smoothness": ".terms", "Velocity": ".terms",
    "At": ".terms.timing", "During": ".terms.timing",
    **{name: ".terms.articulated" for name in (
        "Collisions", "ComConsistency", "Contact", "HeelStrike", "JointLimits", "JointValue", "MaxStep",
        "MidpointDynamics", "MusclePower", "NoPenetration", "Periodic", "Pose", "Rest", "TorqueBound")},
}

__all__ = sorted(_LAZY)


def __getattr__(name: str) -> Any:
    """Import a public name's module on first access (PEP 562) and cache the name here."""
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'spacetime' has no attribute {name!r}")
    value = getattr(importlib.import_module(module, __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


if TYPE_CHECKING:  # for type checkers and IDEs: the eager imports
    from .basis import Basis
    from .character import Character, ForceChannel, Particle
    from .character.multibody import Multibody
    from .editor import Editor
    from .io.scene import Scene, load_scene
    from .run import Overrides, run_scene
    from .errors import SceneError, SpacetimeError
    from .motion import Motion, Violation
    from .problem import Problem
    from .solver import CompiledProblem, Iterate, SolverOptions, solve
    from .terms import Duration, Effort, ForceBound, KeepOut, Position, Smoothness, Velocity
    from .terms.articulated import (Collisions, ComConsistency, Contact, HeelStrike, JointLimits, JointValue,
                                    MaxStep, MidpointDynamics, MusclePower, NoPenetration, Periodic, Pose, Rest, TorqueBound)
    from .terms.timing import At, During
    from .validation import Verdict, judge
