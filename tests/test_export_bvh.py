"""BVH export: the file's own structure, and a round trip through Blender's BVH importer."""

import numpy as np
import pytest

from spacetime.export.bvh import bvh_text, write_bvh
from test_export_gltf import blender_read


def _parse(text: str):
    """A small independent BVH reader: joint names with channel counts, and the frame table."""
    head, motion = text.split("MOTION\n")
    joints = []
    for line in head.splitlines():
        w = line.split()
        if w and w[0] in ("ROOT", "JOINT"):
            joints.append([w[1], 0])
        if w and w[0] == "CHANNELS":
            joints[-1][1] = int(w[1])
    rows = motion.splitlines()
    n = int(rows[0].split()[1])
    h = float(rows[1].split()[2])
    table = np.array([[float(x) for x in r.split()] for r in rows[2:]])
    assert table.shape[0] == n
    return joints, h, table


def test_arm_bvh_structure(arm):
    m, _ = arm
    joints, h, table = _parse(bvh_text(m))
    assert joints == [["base", 6], ["upper", 3], ["lower", 3]]
    assert h == pytest.approx(m.times[1] - m.times[0])
    assert table.shape[1] == 12
    # root position channels: the base's world position, y-up (x, z, -y), metres
    p = m.bodies["base"]["position"]
    np.testing.assert_allclose(table[:, :3], np.stack([p[:, 0], p[:, 2], -p[:, 1]], 1), atol=1e-8)
    # the elbow turns about MuJoCo's y axis, i.e. about -z in y-up: only the Z rotation column moves
    assert np.ptp(table[:, 9]) > 90 and np.ptp(table[:, 10]) < 1e-6 and np.ptp(table[:, 11]) < 1e-6


def test_particle_bvh_single_root(particle):
    m, _ = particle
    joints, _, table = _parse(bvh_text(m, units="cm"))
    assert joints == [["particle", 6]]
    np.testing.assert_allclose(table[:, :3] / 100.0, _yup(m, m.bodies["particle"]["position"]), atol=1e-8)
    assert np.all(table[:, 3:] == 0)


def _yup(m, p):
    from spacetime.export.frames import axes_of

    return axes_of(m).point(p)


def _joint_positions_mujoco(m):
    """Where each BVH joint should be, from MuJoCo itself: the anchor of a body's hinge, else its origin."""
    import mujoco
    from synth import ARM_XML

    model = mujoco.MjModel.from_xml_path(str(ARM_XML))
    data = mujoco.MjData(model)
    want = {b: [] for b in m.bodies}
    for q in m.q:
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)  # xanchor
        for b in m.bodies:
            bid = model.body(b).id
            hinges = [j for j in range(model.body_jntadr[bid], model.body_jntadr[bid] + model.body_jntnum[bid])
                      if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]
            want[b].append(data.xanchor[hinges[0]].copy() if hinges else data.xpos[bid].copy())
    return {b: np.array(v) for b, v in want.items()}


@pytest.mark.slow
def test_blender_bvh_round_trip_arm(arm, tmp_path):
    m, _ = arm
    got = blender_read("bvh", write_bvh(m, tmp_path / "arm.bvh"), tmp_path / "bvh.json",
                       1.0 / (m.times[1] - m.times[0]))
    want = _joint_positions_mujoco(m)
    n = len(m.times)
    assert len(got["frames"]) == n
    for b, w in want.items():
        heads = np.array(got["heads"][b])[:n]
        np.testing.assert_allclose(heads, w, atol=1e-5, err_msg=b)  # Blender is z-up like MuJoCo


@pytest.mark.slow
def test_blender_bvh_round_trip_particle(particle, tmp_path):
    m, _ = particle
    got = blender_read("bvh", write_bvh(m, tmp_path / "p.bvh"), tmp_path / "bvh.json",
                       1.0 / (m.times[1] - m.times[0]))
    heads = np.array(got["heads"]["particle"])[: len(m.times)]
    p = _yup(m, m.bodies["particle"]["position"])
    # Blender turns y-up into z-up: (x, y, z) -> (x, -z, y)
    np.testing.assert_allclose(heads, np.stack([p[:, 0], -p[:, 2], p[:, 1]], 1), atol=1e-5)
