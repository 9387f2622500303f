import shutil
import sys
from pathlib import Path

import pytest

from spacetime.motion import Motion
from spacetime.viewer.server import THREE_FILES

sys.path.insert(0, str(Path(__file__).parent))

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"


@pytest.fixture
def examples() -> Path:
    return EXAMPLES


@pytest.fixture
def arm(tmp_path):
    """An articulated motion (tests/fixtures/arm.xml) saved as OUT/motion.json; returns (Motion, OUT)."""
    from synth import arm_motion

    out = tmp_path / "arm"
    out.mkdir()
    arm_motion().save(out / "motion.json")
    return Motion.load(out), out  # through JSON, as every consumer reads it


@pytest.fixture(params=[2, 3], ids=["particle2d", "particle3d"])
def particle(request, tmp_path):
    from synth import particle_motion

    out = tmp_path / f"p{request.param}"
    out.mkdir()
    particle_motion(request.param).save(out / "motion.json")
    return Motion.load(out), out


def need(program: str) -> str:
    path = shutil.which(program)
    if path is None:
        pytest.skip(f"{program} is not installed (apt-get install {program}; .ci/run installs it)")
    return path


@pytest.fixture
def fake_three(tmp_path):
    """A stand-in three package, so these tests do not need npm."""
    d = tmp_path / "three"
    for rel in THREE_FILES.values():
        (d / rel).parent.mkdir(parents=True, exist_ok=True)
        (d / rel).write_text(f"// {rel}\n")
    return d
