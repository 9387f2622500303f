"""Files that ship with Spacetime: the example scenes and the MJCF models they use.

A built wheel carries them in ``spacetime/examples/`` (setup.py copies the checkout's examples/ there); a
checkout or an editable install reads the checkout's examples/ folder itself.
"""

from __future__ import annotations

from pathlib import Path

BUNDLED_EXAMPLES = Path(__file__).parent / "examples"
CHECKOUT_EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def examples_dir() -> Path:
    """The folder of example scenes (*.toml) and their MJCF files (*.xml): the package's own copy if it has
    one, else the checkout's examples/. Raises FileNotFoundError when neither holds a scene."""
    for d in (BUNDLED_EXAMPLES, CHECKOUT_EXAMPLES):
        if d.is_dir() and any(d.glob("*.toml")):
            return d
    raise FileNotFoundError(f"no bundled examples in {BUNDLED_EXAMPLES} or {CHECKOUT_EXAMPLES}: "
                            "reinstall spacetime-motion, or run from a checkout")


def example_files() -> list[Path]:
    """Every example file (scenes and the MJCF models they name), sorted by name."""
    d = examples_dir()
    return sorted(p for p in d.iterdir() if p.is_file() and p.suffix in (".toml", ".xml"))
