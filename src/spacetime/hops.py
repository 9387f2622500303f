"""Long motions made of one hop repeated: K hops of a one-hop scene, end to end.

``repeat_hops(problem, K)`` takes a scene that moves a figure from a start pose to a landing pose (a jump:
crouch, take off, fly, land) and makes the motion that does it K times in a row, over K times the
duration on K times the sample intervals (the same step h):

- goals at the start stay at the start; goals at the end (the landing pose, rest) move to the end of hop K,
  the landing pose shifted by K - 1 times the hop's displacement (the root's translation from the start
  pose to the landing pose, read from the scene); with ``pose_between`` (default) the landing pose of hop
  k is also required at the end of hop k, shifted by k - 1 hops: the landing of hop k is the take-off of
  hop k + 1; ``rest_between`` also stops the figure there (then the hops decouple);
- goals and costs timed during an interval are repeated in every hop, as *one* term that applies in all
  of them (``Phases``); contacts of the same body point (the take-off and the landing of the base's back
  edge) become one contact whose phases are the union of theirs, so that the landing of hop k and the
  take-off of hop k + 1 are one contact phase and the force unknowns per sample do not grow with K (one
  contact channel per phase would make the NLP's size grow as K^2);
- goals at an instant inside the hop are repeated at that instant of every hop (poses shifted);
- always-on goals and costs (joint and torque limits, effort, no penetration) stay as they are.

``python -m spacetime.hops SCENE K -o OUT.toml`` writes the K-hop scene file.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

import numpy as np

from .errors import SceneError
from .problem import Problem, Refine
from .terms.base import Term
from .terms.timing import ALWAYS, At, During, Phases, Timing, intervals_of

_EPS = 1e-9


def hop_displacement(problem: Problem) -> tuple[np.ndarray, "object", "object"]:
    """The change of q over one hop on the root's translation dofs (zero elsewhere), with the start and
    landing pose goals it was read from."""
    from .character.multibody import Multibody
    from .terms.articulated import Pose

    c = problem.character
    if not isinstance(c, Multibody):
        raise SceneError("character", "an articulated figure (MJCF) for repeated hops", type(c).__name__)
    T = problem.duration
    start = [g for g in problem.goals if isinstance(g, Pose) and not g.dofs and isinstance(g.when, At)
             and abs(g.when.time(T)) < _EPS]
    end = [g for g in problem.goals if isinstance(g, Pose) and not g.dofs and isinstance(g.when, At)
           and abs(g.when.time(T) - T) < _EPS]
    if len(start) != 1 or len(end) != 1:
        raise SceneError("constraint", "one full pose at the start and one at the end (the hop's take-off "
                         "and landing poses)", f"{len(start)} and {len(end)}")
    translation = np.zeros(c.nq, bool)
    for j in c.joints:
        if c.bodies[j.body].parent < 0 and j.type == "slide":
            translation[j.qadr] = True
        elif j.type == "free":
            translation[j.qadr:j.qadr + 3] = True
    d = np.where(translation, np.asarray(end[0].value) - np.asarray(start[0].value), 0.0)
    return d, start[0], end[0]


def _merge(intervals: list[tuple[float, float]]) -> tuple[tuple[float, float], ...]:
    out: list[list[float]] = []
    for a, b in sorted(intervals):
        if out and a <= out[-1][1] + _EPS:
            out[-1][1] = max(out[-1][1], b)
        else:
            out.append([a, b])
    return tuple((float(a), float(b)) for a, b in out)


def _timing(ivs: tuple[tuple[float, float], ...]) -> Timing:
    return During(*ivs[0]) if len(ivs) == 1 else Phases(ivs)


def repeat_hops(problem: Problem, hops: int, *, pose_between: bool = True, rest_between: bool = False) -> Problem:
    """The one-hop ``problem`` repeated ``hops`` times end to end (see the module docstring)."""
    from .terms.articulated import Contact, JointValue, Pose, Rest

    if not isinstance(hops, int) or hops < 1:
        raise SceneError("hops", "a whole number of hops, at least 1", hops)
    if problem.free_time:
        raise SceneError("time.duration", "a fixed duration for repeated hops", "{min, max}")
    if problem.switches:
        raise SceneError("constraint", "contact phases with fixed times for repeated hops (no {min, max} ends)",
                         problem.switches[0].describe())
    d, _, end_pose = hop_displacement(problem)
    c = problem.character
    T0, K = problem.duration, hops
    T = K * T0

    def at(t: float) -> At:
        return At("start") if abs(t) < _EPS else (At("end") if abs(t - T) < _EPS else At(float(t)))

    def shifted(g: Term, k: int) -> Term:
        """Goal g moved k hops forward in space."""
        if isinstance(g, Pose):
            dd = d if not g.dofs else np.array([d[c.dof_index(n)] for n in g.dofs])
            return replace(g, value=tuple(float(v) for v in np.asarray(g.value) + k * dd))
        if isinstance(g, JointValue) and g.joint in c.dof_names:
            return replace(g, value=float(g.value + k * d[c.dof_index(g.joint)]))
        return g

    goals: list[Term] = []
    phased: dict[object, list] = {}  # key -> [template goal, names, intervals]
    for g in problem.goals:
        w = g.when
        if w == ALWAYS:
            goals.append(g)
        elif isinstance(w, At):
            t = w.time(T0)
            if abs(t) < _EPS:
                goals.append(replace(g, when=At("start")))
            elif abs(t - T0) < _EPS:
                between = (g is end_pose and pose_between) or (isinstance(g, Rest) and rest_between)
                for k in range(0 if between else K - 1, K):
                    gk = shifted(g, k)
                    goals.append(replace(gk, when=at((k + 1) * T0),
                                         name=g.name if k == K - 1 else f"{g.name} (hop {k + 1})"))
            else:
                for k in range(K):
                    goals.append(replace(shifted(g, k), when=At(k * T0 + t),
                                         name=g.name if K == 1 else f"{g.name} (hop {k + 1})"))
        else:
            ivs = [(k * T0 + a, k * T0 + b) for k in range(K) for a, b in intervals_of(w)]
            key = ("contact", g.body, g.point, g.mu, g.height, g.weight) if isinstance(g, Contact) else id(g)
            entry = phased.setdefault(key, [g, [], []])
            entry[1].append(g.name)
            entry[2] += ivs
            if len(entry[1]) == 1:
                goals.append(key)  # its place among the goals
    out = []
    for g in goals:
        if isinstance(g, Term):
            out.append(g)
            continue
        tmpl, names, ivs = phased[g]
        out.append(replace(tmpl, name=" + ".join(names), when=_timing(_merge(ivs))))
    costs = []
    for cst in problem.costs:
        w = cst.when
        if w == ALWAYS:
            costs.append(cst)
        elif isinstance(w, At):
            raise SceneError(f"objective {cst.name!r}.at", "costs always or during intervals for repeated hops",
                             w.describe())
        else:
            costs.append(replace(cst, when=_timing(_merge([(k * T0 + a, k * T0 + b) for k in range(K)
                                                             for a, b in intervals_of(w)]))))
    refine = tuple(Refine(k * T0 + r.t0, k * T0 + r.t1, r.factor) for k in range(K) for r in problem.refine)
    p = Problem(c, T, K * (problem.samples - 1) + 1, basis=problem.basis, force_basis=problem.force_basis,
                refine=refine, formulation=problem.formulation)
    for g in out:
        p.add(g)
    for cst in costs:
        p.minimize(cst)
    return p


# -- writing the scene file -------------------------------------------------------------------------------
def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        return repr(float(v))
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(v)


def scene_toml(problem: Problem, scene_dir: Path | str = ".", header: str = "") -> str:
    """The scene file of ``problem`` (TOML), the model path relative to ``scene_dir``."""
    import os

    d = problem.describe()
    ch = dict(d["character"])
    if "model" in ch:
        ch["model"] = os.path.relpath(ch["model"], scene_dir)
    lines = [f"# {ln}" if ln else "#" for ln in header.splitlines()]
    lines += ["[character]"] + [f"{k} = {_toml_value(v)}" for k, v in ch.items()]
    lines += ["", "[time]"] + [f"{k} = {_toml_value(v)}" for k, v in d["time"].items()]
    if "basis" in d:
        lines += ["", "[basis]", f"type = {_toml_value(d['basis']['q']['type'])}"]
    if "formulation" in d:
        lines += ["", "[formulation]"] + [f"{k} = {_toml_value(v)}" for k, v in d["formulation"].items()]
    for section in ("constraint", "objective"):
        for t in d[section]:
            lines += ["", f"[[{section}]]"] + [f"{k} = {_toml_value(v)}" for k, v in t.items()]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    from .io.scene import load_scene

    ap = argparse.ArgumentParser(prog="python -m spacetime.hops", description="Repeat a one-hop scene K times.")
    ap.add_argument("scene")
    ap.add_argument("hops", type=int)
    ap.add_argument("-o", "--out", help="scene file to write (default: print it)")
    ap.add_argument("--rest-between", action="store_true")
    ap.add_argument("--samples", type=int, help="samples of one hop (default: the scene's)")
    a = ap.parse_args(argv)
    one = load_scene(a.scene).problem
    p = repeat_hops(one if a.samples is None else one.with_samples(a.samples), a.hops, rest_between=a.rest_between)
    out = Path(a.out) if a.out else None
    header = (f"{a.hops} hops of {Path(a.scene).name}, end to end (made by `python -m spacetime.hops "
              f"{a.scene} {a.hops}{' --rest-between' if a.rest_between else ''}"
              f"{f' --samples {a.samples}' if a.samples is not None else ''}"
              f"{' -o ' + a.out if a.out else ''}`: regenerate it when that scene changes).\n"
              "Each contact point is one contact over every phase in which it touches the floor: the landing of\n"
              "hop k and the take-off of hop k + 1 are one phase.")
    text = scene_toml(p, out.parent if out else Path.cwd(), header)
    if out:
        out.write_text(text)
    else:
        print(text, end="")


if __name__ == "__main__":
    main()
