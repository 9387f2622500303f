"""The validation package's public names under their historical import path (``spacetime.validate``).

Everything lives in ``spacetime.validation`` (one module per check, and ``judge`` for the verdict)."""

from .validation import *  # noqa: F401,F403
from .validation import __all__  # noqa: F401
from .validation.common import _copy_model, _differences  # noqa: F401
from .validation.flight import _flight_mask, _runs  # noqa: F401
from .validation.inverse import _variational_rows  # noqa: F401
