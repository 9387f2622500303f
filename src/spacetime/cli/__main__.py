"""``python -m spacetime.cli``: the ``spacetime`` command."""

from . import main

main()
