"""`make bench`: Spacetime against the peers (benchmarks/compare.py --compiled), table + JSON."""

import runpy
import sys
from pathlib import Path

if __name__ == "__main__":
    sys.argv = [sys.argv[0], "--compiled", *sys.argv[1:]]
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    runpy.run_path(str(Path(__file__).resolve().parent / "compare.py"), run_name="__main__")
