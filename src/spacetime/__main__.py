"""``python -m spacetime``: the ``spacetime`` command (``spacetime.cli``)."""

from .cli import main

main()
