"""Transcription: a Problem becomes one staged sparse NLP over all samples (CasADi expressions)."""

from .grid import TimeGrid
from .models import Model, Step, SymbolicModel, register_model, symbolic_model
from .nlp import DYNAMICS, Transcription, transcribe
from .shared import SharedDynamics

__all__ = ["DYNAMICS", "Model", "SharedDynamics", "Step", "SymbolicModel", "TimeGrid", "Transcription",
           "register_model", "symbolic_model", "transcribe"]

# Articulated characters register their model and term compilers on import.
from . import multibody as _multibody  # noqa: E402,F401
from . import articulated as _articulated  # noqa: E402,F401
from . import actuators as _actuators  # noqa: E402,F401
from . import contact as _contact  # noqa: E402,F401
from . import guards as _guards  # noqa: E402,F401
from . import collisions as _collisions  # noqa: E402,F401
from . import impact as _impact  # noqa: E402,F401
from . import collocation as _collocation  # noqa: E402,F401  (registers "hermite-simpson" with transcribe)
