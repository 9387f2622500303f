"""Motions we make ourselves, so exporters and the viewer are tested without the solver or other branches.

``arm_motion`` poses the MJCF fixture tests/fixtures/arm.xml along a smooth q trajectory and computes the
body poses with MuJoCo's own forward kinematics (mj_kinematics), exactly the numbers a solve would store.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from spacetime.motion import Articulated, Motion, SolverInfo

FIXTURES = Path(__file__).parent / "fixtures"
ARM_XML = FIXTURES / "arm.xml"


def arm_motion(n: int = 41, duration: float = 1.0, times: np.ndarray | None = None) -> Motion:
    """``times``: any grid over [0, duration] instead of n uniform samples (a non-uniform one, say)."""
    import mujoco

    model = mujoco.MjModel.from_xml_path(str(ARM_XML))
    data = mujoco.MjData(model)
    t = np.linspace(0.0, duration, n) if times is None else np.asarray(times, float)
    n, duration = len(t), float(t[-1])
    s = t / duration
    q = np.stack([0.6 * s,                                  # root_x: slides forward
                  0.25 * np.sin(np.pi * s),                 # root_z: a hop
                  0.4 * np.sin(2 * np.pi * s),              # root_pitch
                  1.2 * np.sin(np.pi * s) - 0.3,            # shoulder
                  -1.5 * np.sin(2 * np.pi * s) + 2.5 * s], axis=1)  # elbow: more than a half turn
    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, i) for i in range(1, model.nbody)]
    pos = {b: [] for b in names}
    quat = {b: [] for b in names}
    tip = []
    for qi in q:
        data.qpos[:] = qi
        mujoco.mj_kinematics(model, data)
        for i, b in enumerate(names, start=1):
            pos[b].append(data.xpos[i].copy())
            quat[b].append(data.xquat[i].copy())
        lower = model.body("lower").id
        tip.append(data.xpos[lower] + data.xmat[lower].reshape(3, 3) @ [0, 0, 0.44])
    tip = np.array(tip)
    dofs = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(model.njnt)]
    nan = np.full((1, 3), np.nan)
    tau = np.vstack([np.full((1, 5), np.nan), np.cos(np.outer(t[1:-1], [1, 2, 3, 4, 5])), np.full((1, 5), np.nan)])
    contact_on = (t >= 0.7)
    cforce = np.where(contact_on[:, None], [[0.0, 0.0, 12.0]], 0.0)
    cforce[-1] = np.nan  # like force channels, the last sample may carry none (null in JSON)
    scene = {"character": {"type": "mjcf", "model": "arm.xml"},
             "time": {"duration": duration, "samples": n},
             "constraint": [{"name": "hand target", "type": "body_position", "body": "lower", "at": 0.5,
                             "value": [float(x) for x in tip[n // 2]]},
                            {"name": "hand down", "type": "contact", "body": "lower", "during": [0.7, 1.0]}],
             "objective": [{"name": "effort", "type": "effort"}]}
    return Motion(
        status="optimal", times=t, dofs=dofs, q=q,
        forces={"shoulder": np.vstack([nan[:, :1], np.sin(t[1:-1])[:, None], nan[:, :1]]),
                "elbow": np.vstack([nan[:, :1], np.cos(t[1:-1])[:, None], nan[:, :1]])},
        bodies={b: {"position": np.array(pos[b]), "orientation": np.array(quat[b])} for b in names},
        objective=1.5, objective_terms={"effort": 1.5}, max_violation=1e-9, violations=[],
        solver=SolverInfo("ipopt", 12, 0.1, 0.05, "Solve_Succeeded"), scene=scene,
        scene_file=str(FIXTURES / "arm.toml"),
        articulated=Articulated.of({"model": "arm.xml", "generalized_forces": tau,
                                    "contacts": {"hand down": {"body": "lower", "point": tip, "force": cforce}}}),
    )


def particle_motion(dim: int = 2, n: int = 31) -> Motion:
    """A ballistic-looking particle path (the numbers need not solve anything: exporters only draw them)."""
    t = np.linspace(0.0, 1.0, n)
    x = t
    h = 0.8 * t * (1 - t)
    p = np.stack([x, h, 0 * t], 1) if dim == 2 else np.stack([x, 0.3 * t, h], 1)
    q = p[:, :dim]
    g = [0.0, -9.81] if dim == 2 else [0.0, 0.0, -9.81]
    jet = np.vstack([np.full((1, dim), np.nan), np.tile([[0.5] + [9.81] * (dim - 1)], (n - 2, 1)),
                     np.full((1, dim), np.nan)])
    scene = {"character": {"type": "particle", "mass": 1.0, "dim": dim, "gravity": g},
             "time": {"duration": 1.0, "samples": n},
             "constraint": [{"name": "a", "type": "position", "at": "start", "value": list(q[0])},
                            {"name": "b", "type": "position", "at": "end", "value": list(q[-1])},
                            {"name": "rock", "type": "keep_out", "center": [0.5] + [0.5] * (dim - 1),
                             "radius": 0.1, "during": [0.0, 1.0]}],
             "objective": [{"name": "fuel", "type": "effort", "force": "jet"}]}
    return Motion(status="optimal", times=t, dofs=["x", "y", "z"][:dim], q=q, forces={"jet": jet},
                  bodies={"particle": {"position": p, "orientation": np.tile([1.0, 0, 0, 0], (n, 1))}},
                  objective=2.0, objective_terms={"fuel": 2.0}, max_violation=0.0, violations=[],
                  solver=SolverInfo("ipopt", 3, 0.01, 0.01, "Solve_Succeeded"), scene=scene,
                  scene_file="/nonexistent/particle.toml")


def mjcf_motion(xml: Path, n: int = 21, duration: float = 1.0, seed: int = 0) -> Motion:
    """Any MJCF model moved along a smooth path in its configuration space (mj_integratePos from qpos0),
    posed by MuJoCo's mj_kinematics: the shape of motion an articulated solve writes."""
    import mujoco

    model = mujoco.MjModel.from_xml_path(str(xml))
    data = mujoco.MjData(model)
    rng = np.random.default_rng(seed)
    v = rng.uniform(-0.6, 0.6, model.nv)
    t = np.linspace(0.0, duration, n)
    # unnamed MJCF bodies are "body<i>", as spacetime.export.geometry names them
    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, i) or f"body{i}" for i in range(1, model.nbody)]
    pos = {b: [] for b in names}
    quat = {b: [] for b in names}
    qs = []
    for ti in t:
        q = model.qpos0.copy()
        mujoco.mj_integratePos(model, q, v * np.sin(np.pi * ti / duration), 1.0)
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        qs.append(q)
        for i, b in enumerate(names, start=1):
            pos[b].append(data.xpos[i].copy())
            quat[b].append(data.xquat[i].copy())
    xml = Path(xml)
    return Motion(
        status="optimal", times=t, dofs=[f"q{k}" for k in range(model.nq)], q=np.array(qs), forces={},
        bodies={b: {"position": np.array(pos[b]), "orientation": np.array(quat[b])} for b in names},
        objective=0.0, objective_terms={}, max_violation=0.0, violations=[],
        solver=SolverInfo("ipopt", 1, 0.0, 0.0, "Solve_Succeeded"),
        scene={"character": {"type": "mjcf", "model": xml.name}, "time": {"duration": duration, "samples": n}},
        scene_file=str(xml.parent / "scene.toml"),
        articulated=Articulated.of({"model": xml.name, "generalized_forces": np.zeros((n, model.nv))}),
    )


def simulated_motion(path: Path, t, Q, G, dofs: list[str] | None = None, forces: dict | None = None,
                     bodies: dict | None = None, scene: dict | None = None, contacts: dict | None = None) -> Motion:
    """A motion MuJoCo simulated (positions ``Q`` on the times ``t``, generalized forces ``G``) of the MJCF file
    ``path``, as a solve would write it; ``dofs`` default to the model's joint names, ``contacts`` are tables
    {name: {body, point, force}}."""
    if dofs is None:
        import mujoco

        m = mujoco.MjModel.from_xml_path(str(path))
        dofs = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(m.njnt)]
    return Motion(status="optimal", times=t, dofs=dofs, q=np.asarray(Q), forces=forces or {}, bodies=bodies or {},
                  objective=0.0, objective_terms={}, max_violation=0.0, violations=[],
                  solver=SolverInfo("ipopt", 0, 0.0, 0.0, "synthetic"), scene=scene or {},
                  articulated=Articulated.of({"model": str(path), "generalized_forces": G, "contacts": contacts or {}}))


def mj_inverse_free(m, q, v, a):
    """MuJoCo's inverse dynamics with contacts and constraints switched off: the generalized force that
    produces acceleration a at (q, v), what our Newtonian rows must equal."""
    import mujoco

    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT) | int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:], d.qacc[:] = q, v, a
    mujoco.mj_inverse(m, d)
    return d.qfrc_inverse.copy()
