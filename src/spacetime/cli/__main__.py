"""``python -m spacetime.cli``: the ``spacetime`` command."""

from . import main

if __name__ == "__main__":
    main()
