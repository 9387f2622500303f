"""The browser viewer: ``spacetime view OUT/ [OUT2/]``. Reads motions only; never imports the solver."""

from .server import ViewerError, ViewerServer, find_three, has_display

__all__ = ["ViewerError", "ViewerServer", "find_three", "has_display"]
