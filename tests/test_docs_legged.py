"""docs/legged.md runs as written: its MJCF and scene written to a scratch folder, its commands run there in
order, each exiting 0; the gait it promises is the one solved (a 0.3 m step, periodic, validated)."""

from __future__ import annotations

import re
import shlex

import numpy as np
from typer.testing import CliRunner

from conftest import ROOT
from spacetime.cli import app

DOC = ROOT / "docs" / "legged.md"


def block(kind: str) -> list[str]:
    return re.findall(rf"^```{kind}\n(.*?)^```", DOC.read_text(), re.M | re.S)


def test_the_legged_page_runs_as_written(tmp_path, monkeypatch):
    (xml,), (toml,) = block("xml"), block("toml")
    (tmp_path / "my-biped.xml").write_text(xml)
    (tmp_path / "my-biped.toml").write_text(toml)
    monkeypatch.chdir(tmp_path)
    lines = [ln.split("  #")[0].strip() for b in block("sh") for ln in b.splitlines()]
    commands = [shlex.split(ln)[1:] for ln in lines if ln.startswith("spacetime ")]
    assert [c[0] for c in commands] == ["check", "solve", "validate", "export", "sweep"]
    for c in commands:
        r = CliRunner().invoke(app, c)
        assert r.exit_code == 0, (c, r.output)
    import spacetime as st

    m = st.Motion.load(tmp_path / "out" / "walk")
    assert m.status == "optimal"
    # the step is the one the page describes: the swing foot lands 0.3 m ahead of the stance foot
    import mujoco

    model = mujoco.MjModel.from_xml_path(str(tmp_path / "my-biped.xml"))
    d = mujoco.MjData(model)
    d.qpos[:] = m.q[-1]
    mujoco.mj_kinematics(model, d)
    shin = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "right_shin")
    foot = d.xpos[shin] + d.xmat[shin].reshape(3, 3) @ np.array([0.0, 0.0, -0.35])
    assert abs(foot[0] - 0.3) < 1e-6 and abs(foot[2]) < 1e-6
    for f in ("walk.glb", "walk.bvh"):
        assert (tmp_path / "out" / f).stat().st_size > 0
    assert len(list((tmp_path / "out" / "steps").glob("*/motion.json"))) == 3
