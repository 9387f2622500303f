"""``python -m spacetime``: the ``spacetime`` command (``spacetime.cli``)."""

from .cli import main

if __name__ == "__main__":
    main()
