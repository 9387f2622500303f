"""The ``spacetime`` command: solve scenes, check them, look at, validate, export and sweep motions.

``app`` (the entry point ``spacetime.cli:app``) is the Typer app of ``common``; each command group registers
its commands on it from its own module, imported here in the order ``spacetime --help`` lists them. Every
command imports CasADi, SciPy, matplotlib and MuJoCo inside itself, so that ``--help`` starts fast.
"""

from __future__ import annotations

import sys

# each registers its commands; in this order (--help lists them so)
from . import solve, export, view, validate, sweep, examples  # noqa: F401,I001
from .common import (DISTRIBUTIONS, EXIT_INTERRUPTED, EXIT_NOT_OPTIMAL, EXIT_SCENE, EXIT_UNDER_RESOLVED, app,
                     package_version)
from .progress import HEARTBEAT_S, _Progress
from .solve import _sigint_deferred

__all__ = ["DISTRIBUTIONS", "EXIT_INTERRUPTED", "EXIT_NOT_OPTIMAL", "EXIT_SCENE", "EXIT_UNDER_RESOLVED",
           "HEARTBEAT_S", "app", "main", "package_version"]


def main() -> None:  # pragma: no cover - console entry point
    sys.exit(app())
