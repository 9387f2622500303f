"""Kelly's five-link biped: the MJCF is Kelly's model, the heel strike is a plastic impact, the gait is periodic.

Kelly's equations (OptimTraj demo/fiveLinkBiped/Derive_Equations.m: angular momentum balances about the
joints in absolute link angles) are written out here from his paper's model, independently of the MJCF and of
our multibody code; MuJoCo's own quantities (mj_forward, mj_fullM, mj_jacSite on the figure with a free
root) check the impact map.
"""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import mujoco
import numpy as np
import pytest

from spacetime.errors import SceneError
from spacetime.io.scene import load_scene
from spacetime.problem import Problem
from spacetime.solver import CompiledProblem
from spacetime.terms.articulated import HeelStrike
from spacetime.terms.library import Effort
from spacetime.transcription import transcribe
from spacetime.transcription.derivcheck import check_derivatives
from spacetime.transcription.impact import end_velocities, impact_function, relabel
from spacetime.transcription.multibody import MultibodyModel
from spacetime.validation import judge

EX = Path(__file__).resolve().parents[1] / "examples"
XML = EX / "five-link-biped.xml"
FOOT = (0.0, 0.0, -0.4)

# getPhysicalParameters.m (RABBIT): links 1..5 = stance tibia, stance femur, torso, swing femur, swing tibia
M = np.array([3.2, 6.8, 20.0, 6.8, 3.2])
I = np.array([0.93, 1.08, 2.22, 1.08, 0.93])
L = np.array([0.4, 0.4, 0.625, 0.4, 0.4])
C = np.array([0.128, 0.163, 0.2, 0.163, 0.128])
G = 9.81
SIGN = np.array([1, 1, 1, -1, -1])  # e_k = SIGN_k (-sin q_k, cos q_k): the legs' swing links point down
# absolute angles -> joint angles (ankle q1, knee q2 - q1, hip q3 - q2, hip q4 - q3, knee q5 - q4)
TREL = np.eye(5) - np.eye(5, k=-1)


def _points() -> dict[str, np.ndarray]:
    """Kelly's joint points P0..P5 and link COMs G1..G5 as coefficients of the unit vectors e_1..e_5."""
    e = np.eye(5)
    P = {"P0": np.zeros(5)}
    P["P1"] = L[0] * e[0]
    P["P2"] = P["P1"] + L[1] * e[1]
    P["P3"] = P["P2"] + L[2] * e[2]
    P["P4"] = P["P2"] + L[3] * e[3]
    P["P5"] = P["P4"] + L[4] * e[4]
    P["G1"] = P["P1"] - C[0] * e[0]
    P["G2"] = P["P2"] - C[1] * e[1]
    P["G3"] = P["P3"] - C[2] * e[2]
    P["G4"] = P["P2"] + C[3] * e[3]
    P["G5"] = P["P4"] + C[4] * e[4]
    return P


PTS = _points()


def _e(q):
    return SIGN[:, None] * np.stack([-np.sin(q), np.cos(q)], 1)


def _edot(q, dq):
    return (SIGN * dq)[:, None] * np.stack([-np.cos(q), -np.sin(q)], 1)


def _eddot(q, dq, ddq):
    return (SIGN * ddq)[:, None] * np.stack([-np.cos(q), -np.sin(q)], 1) - (SIGN * dq**2)[:, None] * \
        np.stack([-np.sin(q), np.cos(q)], 1)


def _cross(a, b):
    return a[0] * b[1] - a[1] * b[0]


def kelly_accelerations(q, dq, u):
    """Kelly's single-stance dynamics (his angular momentum balances, solved for q'')."""
    def residual(ddq):
        E, A = _e(q), _eddot(q, dq, ddq)
        pos = {k: v @ E for k, v in PTS.items()}
        acc = {k: v @ A for k, v in PTS.items()}
        rows = []
        for about, links, uk in (("P0", range(5), 0), ("P1", range(1, 5), 1), ("P2", range(2, 5), 2),
                                 ("P2", range(3, 5), 3), ("P4", range(4, 5), 4)):
            torque = sum(_cross(pos[f"G{i+1}"] - pos[about], np.array([0.0, -M[i] * G])) for i in links) + u[uk]
            inertia = sum(_cross(pos[f"G{i+1}"] - pos[about], M[i] * acc[f"G{i+1}"]) + ddq[i] * I[i] for i in links)
            rows.append(torque - inertia)
        return np.array(rows)

    r0 = residual(np.zeros(5))
    MM = -np.column_stack([residual(np.eye(5)[j]) - r0 for j in range(5)])
    return np.linalg.solve(MM, r0)


def kelly_heel_strike(qm, dqm):
    """Kelly's heel-strike map (angular momentum about the new stance foot and joints conserved) with his
    left-right relabel q+ = q-[5, 4, 3, 2, 1]: returns (q+, q'+)."""
    qp = qm[::-1].copy()

    def momenta(q, dq, terms):
        E, V = _e(q), _edot(q, dq)
        pos = {k: v @ E for k, v in PTS.items()}
        vel = {k: v @ V for k, v in PTS.items()}
        return np.array([sum(_cross(pos[f"G{i+1}"] - pos[about], M[i] * vel[f"G{i+1}"]) + dq[i] * I[i]
                             for i in links) for about, links in terms])

    before = momenta(qm, dqm, (("P5", range(5)), ("P4", range(4)), ("P2", range(3)), ("P2", range(2)),
                               ("P1", range(1))))
    after_terms = (("P0", range(5)), ("P1", range(1, 5)), ("P2", range(2, 5)), ("P2", range(3, 5)),
                   ("P4", range(4, 5)))
    A = np.column_stack([momenta(qp, np.eye(5)[j], after_terms) for j in range(5)])
    return qp, np.linalg.solve(A, before)


def _extended_mujoco():
    """The MJCF with the stance foot released: two slides (x, z) on the root before its ankle."""
    xml = XML.read_text().replace('<joint name="stance_ankle"',
                                  '<joint name="root_x" type="slide" axis="1 0 0"/>'
                                  '<joint name="root_z" type="slide" axis="0 0 1"/><joint name="stance_ankle"')
    return mujoco.MjModel.from_xml_string(xml)


STATES = [(np.array([-0.3, 0.7, 0.0, -0.5, -0.6]), np.array([1.0, -0.5, 0.3, 2.0, -1.5])),
          (np.array([0.2, 0.25, -0.1, 0.4, -0.2]), np.array([-0.7, 0.4, 1.1, -0.2, 0.9])),
          (np.array([-0.25, 0.1, 0.3, 0.45, 0.1]), np.array([-1.2, -0.8, 0.2, 1.6, 2.4]))]


@pytest.mark.parametrize("k", range(3))
def test_mjcf_is_kellys_model(k):
    """MuJoCo's forward dynamics of the MJCF equal Kelly's (mass matrix, gravity, Coriolis, the motors)."""
    m = mujoco.MjModel.from_xml_path(str(XML))
    d = mujoco.MjData(m)
    q, dq = STATES[k]
    u = np.array([0.0, 30.0, -20.0, 10.0, -5.0]) * (k + 1) / 3
    d.qpos[:], d.qvel[:], d.ctrl[:] = TREL @ q, TREL @ dq, u[1:]
    mujoco.mj_forward(m, d)
    ddq = np.linalg.solve(TREL, d.qacc)
    np.testing.assert_allclose(ddq, kelly_accelerations(q, dq, u), rtol=1e-9, atol=1e-9)


def test_impact_map_is_a_plastic_impact_and_kellys_heel_strike():
    """impact(q, v-) satisfies M_e (v+ - v-) = J^T Lambda and J v+ = 0 with MuJoCo's M and J of the figure
    with a free root; with the relabel it is Kelly's heel-strike map."""
    sc = load_scene(EX / "five-link-biped.toml")
    c = sc.problem.character
    model = MultibodyModel(c)
    f = impact_function(model, "swing_tibia", FOOT)
    R, r = relabel(c)
    me = _extended_mujoco()
    de = mujoco.MjData(me)
    site = mujoco.mj_name2id(me, mujoco.mjtObj.mjOBJ_SITE, "swing_foot")
    for qa, dqa in STATES:
        q, v = TREL @ qa, TREL @ dqa
        v_plus, lam, root_v = (np.asarray(x).ravel() for x in f(q, v))
        de.qpos[:] = np.r_[0.0, 0.0, q]
        mujoco.mj_forward(me, de)
        Me = np.zeros((me.nv, me.nv))
        mujoco.mj_fullM(me, de, Me)
        jp = np.zeros((3, me.nv))
        mujoco.mj_jacSite(me, de, jp, None, site)
        J = jp[[0, 2]]
        vm, vp = np.r_[0.0, 0.0, v], np.r_[root_v, v_plus]
        np.testing.assert_allclose(Me @ (vp - vm), J.T @ lam, atol=1e-9)
        np.testing.assert_allclose(J @ vp, 0.0, atol=1e-12)
        qk, dqk = kelly_heel_strike(qa, dqa)
        np.testing.assert_allclose(R @ q + r, TREL @ qk, atol=1e-12)
        np.testing.assert_allclose(np.linalg.solve(TREL, R @ v_plus), dqk, rtol=1e-9, atol=1e-9)


def test_relabel_from_names_is_the_mirror():
    c = load_scene(EX / "five-link-biped.toml").problem.character
    R, r = relabel(c)
    np.testing.assert_allclose(R @ R, np.eye(5), atol=1e-14)   # relabelling twice is the identity
    R2, _ = relabel(c, ("stance_tibia=swing_tibia", "stance_femur=swing_femur"))
    np.testing.assert_array_equal(R, R2)
    with pytest.raises(SceneError, match="mirror"):
        relabel(c, ("stance_tibia=nobody",))


@pytest.fixture(scope="module")
def shipped():
    """The shipped scene solved once from the default guess: (scene, compiled problem, motion)."""
    sc = load_scene(EX / "five-link-biped.toml")
    cp = CompiledProblem(sc.problem, sc.solver)
    return sc, cp, cp.solve()


def test_gait_solves_periodic_through_the_heel_strike(shipped):
    """The shipped scene from the default guess: optimal, periodic to 1e-6 through Kelly's heel-strike map,
    within the motors' range, the swing foot above the floor and 0.4 m ahead at T, physical by validate
    (which also walks it five steps in a row through MuJoCo's own heel strike)."""
    sc, cp, mo = shipped
    assert mo.status == "optimal", mo.status
    Q = mo.q
    h = mo.times[1] - mo.times[0]
    v0 = (-3 * Q[0] + 4 * Q[1] - Q[2]) / (2 * h)
    vT = (3 * Q[-1] - 4 * Q[-2] + Q[-3]) / (2 * h)
    qk, dqk = kelly_heel_strike(np.linalg.solve(TREL, Q[-1]), np.linalg.solve(TREL, vT))
    np.testing.assert_allclose(Q[0], TREL @ qk, atol=1e-6)
    np.testing.assert_allclose(v0, TREL @ dqk, atol=1e-6)
    for name, f in mo.forces.items():
        assert np.nanmax(np.abs(f)) <= 100 + 1e-6, name
    m = sc.problem.character.mj_model
    d = mujoco.MjData(m)
    site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "swing_foot")
    foot = []
    for q in Q:
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        foot.append(d.site_xpos[site].copy())
    foot = np.array(foot)
    assert foot[:, 2].min() >= -1e-7 and foot[1:-1, 2].max() > 0.02
    np.testing.assert_allclose(foot[-1, [0, 2]], [0.4, 0.0], atol=1e-7)
    np.testing.assert_allclose(foot[0, [0, 2]], [-0.4, 0.0], atol=1e-7)  # where the old stance foot was
    # the impulse pushes and the trailing foot leaves the floor
    _, lam, root_v = impact_function(cp.tr.model, "swing_tibia", FOOT)(Q[-1], vT)
    assert float(lam[1]) > 0 and float(root_v[1]) > 0
    verdict = judge(mo)
    assert verdict.exit_code == 0, [str(f) for f in verdict.findings]
    g = verdict.gait
    assert g is not None and g.ok and len(g.final_errors) == 5 and max(g.final_errors) < 0.02, g


def test_mujocos_strike_is_the_impact_map(shipped):
    """validation.gait's strike (MuJoCo's M and J of the released MJCF, built with MjSpec) is the
    transcription's impact map, and its measured relabel is the derived one."""
    from spacetime.character.mirror import mirror_permutation
    from spacetime.validation.gait import _released, relabel_measured, strike

    sc, cp, mo = shipped
    m = sc.problem.character.mj_model
    me, dof, qadr = _released(mo)
    f = impact_function(cp.tr.model, "swing_tibia", FOOT)
    for qa, dqa in STATES:
        q, v = TREL @ qa, TREL @ dqa
        vp, lam, root_v = strike(me, dof, qadr, q, v, "swing_tibia", FOOT)
        want = [np.asarray(x).ravel() for x in f(q, v)]
        for got, w in zip((vp, lam), want[:2]):
            np.testing.assert_allclose(got, w, rtol=1e-9, atol=1e-9)
        # the released root's slides follow its hinge there (turned axes): the same speed
        np.testing.assert_allclose(np.linalg.norm(root_v), np.linalg.norm(want[2]), rtol=1e-9)
    names = sc.problem.character.body_names
    R, r = relabel_measured(m, mirror_permutation(names))
    R2, r2 = relabel(sc.problem.character)
    np.testing.assert_allclose(R, R2, atol=1e-12)
    np.testing.assert_allclose(r, r2, atol=1e-12)


def test_a_step_without_the_impact_fails_the_gait_cycles():
    """The check can fail: a step made periodic with continuous velocities (no impact) replays fine as
    one step, but walked through MuJoCo's heel strike it does not repeat."""
    import spacetime as st
    from spacetime.terms.library import Position
    from spacetime.validation.gait import gait_cycles

    p = load_scene(EX / "five-link-biped.toml").problem
    R, r = relabel(p.character)
    goals = [g for g in p.goals if not isinstance(g, HeelStrike)]
    goals.append(Position((0.4, 0.0, 0.0), body="swing_tibia", point=FOOT).at_end())
    tr = transcribe(p.replaced(goals=goals))
    v0, vT = end_velocities(tr)
    tr.add_constraint("pose", tr.Q[:, 0] - (ca.DM(R) @ tr.Q[:, tr.n - 1] + ca.DM(r)), time=0.8)
    tr.add_constraint("velocity", v0 - ca.DM(R) @ vT, time=0.8)
    mo = st.solve(tr)
    assert mo.status == "optimal"
    mo.scene = {**(mo.scene or {}), "constraint": [{"type": "heel_strike", "body": "swing_tibia",
                                                    "point": list(FOOT)}]}
    g = gait_cycles(mo)
    assert g.final_errors[0] < 0.01     # the first step is physical
    assert not g.ok and max(g.final_errors) > 0.1, g


def test_heel_strike_rows_derivatives():
    """The heel-strike rows (with the friction rows on) against central differences."""
    c = load_scene(EX / "five-link-biped.toml").problem.character
    p = Problem(character=c, duration=0.8, samples=9,
                goals=[HeelStrike(body="swing_tibia", point=FOOT, step_length=0.4, mu=0.8)], costs=[Effort()])
    tr = transcribe(p)
    chk = check_derivatives(tr)
    assert chk.ok(1e-5), str(chk)
    v0, vT = end_velocities(tr)
    assert v0.shape == (5, 1) and vT.shape == (5, 1)


def test_heel_strike_needs_a_pinned_planar_chain():
    p = load_scene(EX / "cartpole.toml").problem
    p = p.replaced(goals=[HeelStrike(body=p.character.body_names[-1])], costs=[Effort()])
    with pytest.raises(SceneError, match="pinned"):
        transcribe(p)


def _one_sided(t, Q, start: bool):
    """q' at an end by the second-order one-sided difference for unequal steps (an independent numpy copy)."""
    if start:
        h1, h2 = t[1] - t[0], t[2] - t[1]
        return (-(2 * h1 + h2) / (h1 * (h1 + h2)) * Q[0] + (h1 + h2) / (h1 * h2) * Q[1]
                - h1 / (h2 * (h1 + h2)) * Q[2])
    h1, h2 = t[-1] - t[-2], t[-2] - t[-3]
    return ((2 * h1 + h2) / (h1 * (h1 + h2)) * Q[-1] - (h1 + h2) / (h1 * h2) * Q[-2]
            + h1 / (h2 * (h1 + h2)) * Q[-3])


@pytest.mark.parametrize("time", [{"duration": 0.8, "samples": 31, "refine": [{"during": [0.0, 0.1], "factor": 3}]},
                                  {"duration": {"min": 0.6, "max": 1.0}, "samples": 31}])
def test_periodic_on_a_refined_grid_and_with_a_free_duration(time):
    """Unequal end steps (a refined start) and a free duration: still periodic through Kelly's heel strike."""
    import tomllib

    from spacetime.io.scene import scene_from_dict

    raw = tomllib.loads((EX / "five-link-biped.toml").read_text())
    raw["time"] = time
    sc = scene_from_dict(raw, EX)
    mo = CompiledProblem(sc.problem, sc.solver).solve()
    assert mo.status == "optimal", mo.status
    t, Q = np.asarray(mo.times), mo.q
    assert isinstance(time["duration"], float) or 0.6 - 1e-6 <= t[-1] <= 1.0 + 1e-6
    qk, dqk = kelly_heel_strike(np.linalg.solve(TREL, Q[-1]), np.linalg.solve(TREL, _one_sided(t, Q, False)))
    np.testing.assert_allclose(Q[0], TREL @ qk, atol=1e-6)
    np.testing.assert_allclose(_one_sided(t, Q, True), TREL @ dqk, atol=1e-6)


def test_a_mirror_that_does_not_put_the_figure_in_place_is_refused():
    """The swing foot named at the wrong point, or a mirror pairing unlike bodies: a SceneError on mirror."""
    c = load_scene(EX / "five-link-biped.toml").problem.character
    for goal in (HeelStrike(body="swing_tibia", point=(0.0, 0.0, -0.3)),
                 HeelStrike(body="swing_tibia", point=FOOT, mirror=("stance_tibia=swing_femur",))):
        p = Problem(character=c, duration=0.8, samples=9, goals=[goal], costs=[Effort()])
        with pytest.raises(SceneError, match="mirror"):
            transcribe(p)
