"""The browser viewer: ``spacetime view OUT/ [OUT2/]``. Reads motions only; never imports the solver (the
editing page's server, ``viewer.editing`` for ``spacetime edit``, is imported on its own and does)."""

from .server import ViewerError, ViewerServer, find_three, has_display

__all__ = ["ViewerError", "ViewerServer", "find_three", "has_display"]
