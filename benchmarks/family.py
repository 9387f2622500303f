"""Held-out problems: does the default strategy solve scenes that no example tunes, to a validated optimum?

The family (generated into a temporary folder, TOML + MJCF like examples/):

- pendulum swing-ups (1 m, 1 kg rod on a hinge, from hanging at rest to upright at rest, least effort)
  with a torque limit far below m g l / 2 = 4.9 N m, so that it needs several pumping swings and the limit
  binds most of the time; several limits, durations and sample counts, each duration longer than the time
  the energy-pumping controller u = u_max sign(w) takes to bring the rod the upright's energy
  (``pumping_time``: a swing-up that cannot gain the energy faster than that one is not posed);
- Kelly's cart-pole swing-up (examples/cartpole.toml, cartpole.xml) with other distances, durations and
  force limits;
- Drake's acrobot (examples/acrobot.toml, acrobot.xml) with other durations and link masses;
- the Luxo jump (examples/luxo-jump.toml, luxo.xml) at other distances and durations (the flight's phase
  times scaled with the duration, the refinement kept over the flight), a heavier and a lighter lamp
  (every mass and inertia of luxo.xml scaled).

Each is solved by ``run_scene`` (what ``spacetime solve`` does, the scene's own settings, nothing else) and
judged by ``validation.judge`` (what ``spacetime validate`` prints). A problem reported infeasible is then
probed independently by continuation on its actuator limits: the same scene with every ctrlrange scaled by
``PROBE_SCALES`` (loosest first), each solve started from the previous motion, down to the problem's own
limits; an optimum there proves the problem feasible.

    PYTHONPATH=src python benchmarks/family.py [--only SUBSTRING ...] [--no-luxo] [--no-probe] [--name family]
        [--no-remedy] [--before OTHER.json] [--render NAME.json]

writes benchmarks/results/NAME.txt (the table and the summary line "default strategy: X/Y validated
optima") and NAME.json. An optimum that validate fails is also solved with error control (``[time]
tolerance = REMEDY_TOLERANCE``, column "with tolerance"). ``--before`` puts another run's status and verdict
beside each problem (the same script on an older tree: ``PYTHONPATH=OLD/src``).
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import tempfile
import time
import tomllib
import traceback
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
EX = ROOT / "examples"
sys.path.insert(0, str(Path(__file__).resolve().parent))
from _harness import RESULTS, table  # noqa: E402

#: Actuator-limit continuation of the feasibility probe: ctrlrange x each factor, loosest first, then x 1.
PROBE_SCALES = (4.0, 2.0, 1.5, 1.25, 1.1)

#: The error-control tolerance an optimum that validate fails is solved again with (validate's default budget).
REMEDY_TOLERANCE = 0.05

PENDULUM_XML = """<mujoco model="pendulum">
  <option gravity="0 0 -9.81"/>
  <worldbody>
    <body name="pole">
      <joint name="hinge" type="hinge" axis="0 1 0"/>
      <geom type="capsule" fromto="0 0 0 0 0 -1" size="0.02" mass="1"/>
    </body>
  </worldbody>
  <actuator><motor name="torque" joint="hinge" ctrllimited="true" ctrlrange="-{lim} {lim}"/></actuator>
</mujoco>
"""

SWING_UP = """[character]
type = "mjcf"
model = "{model}"
[time]
duration = {duration}
samples = {samples}
[[constraint]]
name = "hanging"
type = "pose"
at = "start"
value = {start}
[[constraint]]
name = "upright"
type = "pose"
at = "end"
value = {end}
[[constraint]]
name = "rest at start"
type = "rest"
at = "start"
[[constraint]]
name = "rest at end"
type = "rest"
at = "end"
{extra}[[constraint]]
name = "limit"
type = "torque_bound"
[[objective]]
name = "effort"
type = "effort"
"""


@dataclass
class Case:
    """One held-out problem: its name, family, the scene's TOML, its model's MJCF and file name."""

    name: str
    family: str
    toml: str
    xml: str
    model: str                     # its file name next to the scene
    params: dict = field(default_factory=dict)


def with_scale(xml: str, scale: float) -> str:
    """``xml`` with every ctrlrange multiplied by ``scale``."""
    def sub(m: re.Match) -> str:
        a, b = (float(v) * scale for v in m.group(1).split())
        return f'ctrlrange="{a:.10g} {b:.10g}"'
    return re.sub(r'ctrlrange="([^"]+)"', sub, xml)


def scale_masses(xml: str, k: float) -> str:
    """``xml`` with every mass and inertia multiplied by ``k`` (geometry unchanged)."""
    def mass(m: re.Match) -> str:
        v = float(m.group(1))
        return f'mass="{v * k:.10g}"'

    def inertia(m: re.Match) -> str:
        return 'diaginertia="' + " ".join(f"{float(v) * k:.10g}" for v in m.group(1).split()) + '"'
    xml = re.sub(r'(?<!\w)mass="([^"]+)"', mass, xml)
    return re.sub(r'diaginertia="([^"]+)"', inertia, xml)


def pumping_time(limit: float, horizon: float = 30.0, dt: float = 1e-4) -> float:
    """When the rod (I = m l^2 / 3, gravity torque m g l / 2 sin theta) driven by u = limit sign(w) from
    rest, hanging, first has the upright's potential energy m g l (inf: not within ``horizon`` s)."""
    inertia, mgl2 = 1.0 / 3.0, 9.81 * 0.5
    th = w = t = 0.0
    while t < horizon:
        if 0.5 * inertia * w * w + mgl2 * (1 - np.cos(th)) >= 2 * mgl2:
            return t
        w += (limit * (np.sign(w) if w else 1.0) - mgl2 * np.sin(th)) / inertia * dt
        th += w * dt
        t += dt
    return float("inf")


def pendulum_cases() -> list[Case]:
    out = []
    for lim, T, n in ((1.0, 6.0, 201), (0.8, 6.0, 101), (0.8, 6.0, 201), (0.8, 6.0, 401), (0.6, 8.0, 201),
                      (0.5, 12.0, 201), (1.2, 5.0, 201), (1.5, 4.0, 201)):
        toml = SWING_UP.format(model="pendulum.xml", duration=T, samples=n, start="[0.0]",
                               end="[3.141592653589793]", extra="")
        assert pumping_time(lim) < T, (lim, T)
        out.append(Case(f"pendulum u<={lim:g} T={T:g} n={n}", "pendulum", toml, PENDULUM_XML.format(lim=lim),
                        "pendulum.xml", dict(limit=lim, duration=T, samples=n)))
    return out


def cartpole_cases() -> list[Case]:
    xml0 = (EX / "cartpole.xml").read_text()
    out = []
    for d, T, F in ((1.0, 2.0, 12.0), (1.0, 2.0, 8.0), (0.5, 2.0, 10.0), (1.5, 2.0, 20.0), (0.0, 2.0, 10.0),
                    (1.0, 3.0, 5.0), (1.0, 4.5, 3.0), (1.5, 1.5, 20.0)):
        xml = xml0.replace('ctrlrange="-20 20"', f'ctrlrange="-{F:g} {F:g}"')
        toml = SWING_UP.format(model="cartpole.xml", duration=T, samples=101, start="[0.0, 0.0]",
                               end=f"[{d}, 3.141592653589793]",
                               extra='[[constraint]]\nname = "rail"\ntype = "joint_limits"\n')
        out.append(Case(f"cartpole d={d:g} T={T:g} |u|<={F:g}", "cartpole", toml, xml, "cartpole.xml",
                        dict(distance=d, duration=T, limit=F)))
    return out


def acrobot_cases() -> list[Case]:
    xml0 = (EX / "acrobot.xml").read_text()
    out = []
    for T, k, lim in ((3.0, 1.0, 8.0), (5.0, 1.0, 8.0), (4.0, 1.5, 8.0), (4.0, 0.7, 8.0), (4.0, 1.0, 5.0),
                      (6.0, 1.0, 4.0)):
        xml = scale_masses(xml0, k).replace('ctrlrange="-8 8"', f'ctrlrange="-{lim:g} {lim:g}"')
        toml = SWING_UP.format(model="acrobot.xml", duration=T, samples=101, start="[0.0, 0.0]",
                               end="[3.141592653589793, 0.0]", extra="")
        out.append(Case(f"acrobot T={T:g} mass x{k:g} |u|<={lim:g}", "acrobot", toml, xml, "acrobot.xml",
                        dict(duration=T, mass_scale=k, limit=lim)))
    return out


def luxo_toml(distance: float, duration: float) -> str:
    """examples/luxo-jump.toml for a jump of ``distance`` m in ``duration`` s: the landing pose moved, the
    phase times and the refined flight scaled with the duration."""
    text = (EX / "luxo-jump.toml").read_text()
    k = duration / 1.0
    text = text.replace("duration = 1.0", f"duration = {duration:g}")
    text = text.replace("value = [0.5, 0.0, 0.0, 0.3, -1.0, 0.9]", f"value = [{distance:g}, 0.0, 0.0, 0.3, -1.0, 0.9]")
    text = re.sub(r"during = \[([0-9.]+), ([0-9.]+)\]",
                  lambda m: f"during = [{float(m.group(1)) * k:.6g}, {float(m.group(2)) * k:.6g}]", text)
    return text


def luxo_cases() -> list[Case]:
    xml0 = (EX / "luxo.xml").read_text()
    out = []
    for d, T, k in ((0.3, 1.0, 1.0), (0.7, 1.0, 1.0), (0.5, 0.8, 1.0), (0.5, 1.2, 1.0), (0.3, 0.8, 1.0),
                    (0.5, 1.0, 1.5), (0.5, 1.0, 0.6), (0.7, 1.2, 1.0)):
        out.append(Case(f"luxo d={d:g} T={T:g} mass x{k:g}", "luxo", luxo_toml(d, T), scale_masses(xml0, k),
                        "luxo.xml", dict(distance=d, duration=T, mass_scale=k)))
    return out


def all_cases() -> list[Case]:
    return pendulum_cases() + cartpole_cases() + acrobot_cases() + luxo_cases()


def write_case(case: Case, folder: Path, scale: float = 1.0) -> Path:
    """The case's scene and model in ``folder`` (its actuator limits x ``scale``); returns the scene path."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / case.model).write_text(with_scale(case.xml, scale))
    path = folder / "scene.toml"
    path.write_text(case.toml)
    tomllib.loads(case.toml)  # a generated scene must parse
    return path


def worst_failure(verdict) -> str:
    """The check that set the verdict's exit code, in a line (empty when it passed)."""
    if verdict.refusal:
        return verdict.refusal
    if verdict.exit_code == 3:  # the dynamics disagree at the samples (an infeasible iterate, typically)
        r = verdict.inverse
        return f"inverse: relative gap {r.max_rel:.3g} to mj_inverse at t = {r.worst_time:.4g} s"
    errs = [f for f in verdict.errors if f.check != "verdict"]
    if not errs:
        return ""
    return f"{errs[0].check}: {' '.join(errs[0].text.split())[:110]}"


def judge_motion(motion) -> tuple[int, str]:
    from spacetime.validation import judge

    try:
        v = judge(motion)
    except Exception as exc:  # a crash of a check is a finding, not the end of the benchmark
        return -1, f"validate raised {type(exc).__name__}: {exc}"[:120]
    return v.exit_code, worst_failure(v)


def probe(case: Case, folder: Path) -> dict:
    """Feasibility by continuation on the actuator limits (``PROBE_SCALES``, then the problem's own):
    each solve starts from the previous motion. Returns the last status, cost and the scale reached."""
    from spacetime.run import Overrides, run_scene

    prev = None
    t0 = time.perf_counter()
    reached = None
    for s in PROBE_SCALES + (1.0,):
        sub = folder / f"probe-{s:g}"
        path = write_case(case, sub, s)
        o = Overrides(init=str(prev)) if prev is not None else None
        m = run_scene(path, o)
        if m.ok:
            m.save(sub / "motion.json")
            prev = sub / "motion.json"
            reached = s
        elif prev is None:
            continue  # not even the loose problem: try the next (still loose) one from the default start
    return dict(probe_status=m.status, probe_cost=float(m.objective), probe_scale=reached,
                probe_time=time.perf_counter() - t0, probe_motion=m)


def run_case(case: Case, folder: Path, do_probe: bool, remedy: bool = True) -> dict:
    from spacetime.run import run_scene

    path = write_case(case, folder)
    t0 = time.perf_counter()
    try:
        m = run_scene(path)
    except Exception as exc:
        traceback.print_exc()
        return dict(name=case.name, family=case.family, status=f"raised {type(exc).__name__}", time=0.0,
                    validated=False)
    wall = time.perf_counter() - t0
    iters = sum(s.iterations for s in m.solve_log) if m.solve_log else m.solver.iterations
    row = dict(name=case.name, family=case.family, **case.params, samples_solved=len(m.times), status=m.status,
               cost=float(m.objective), iterations=int(iters), time=wall, max_violation=float(m.max_violation))
    code, worst = judge_motion(m)
    row.update(validate=code, worst_check=worst, validated=bool(m.ok and code == 0))
    if remedy and m.ok and code != 0:  # an optimum validate fails: with error control ([time] tolerance) instead?
        tol_case = Case(case.name, case.family, case.toml.replace("[time]\n", f"[time]\ntolerance = {REMEDY_TOLERANCE:g}\n", 1),
                        case.xml, case.model)
        t1 = time.perf_counter()
        mt = run_scene(write_case(tol_case, folder / "tolerance"))
        row.update(tol_status=mt.status, tol_samples=len(mt.times), tol_cost=float(mt.objective),
                   tol_time=time.perf_counter() - t1, tol_validate=judge_motion(mt)[0])
    if not m.ok and do_probe:
        p = probe(case, folder)
        pm = p.pop("probe_motion")
        row.update(p)
        if pm.ok:
            row["probe_validate"], _ = judge_motion(pm)
        row["feasible"] = bool(pm.ok)
    return row


COLS = [("name", "problem", ""), ("samples_solved", "n", "d"), ("status", "status", ""), ("cost", "cost", ".4g"),
        ("iterations", "iters", "d"), ("time", "time s", ".1f"), ("validate", "validate", "d"),
        ("probe", "probe (limit continuation)", ""), ("tol", "with tolerance", ""),
        ("worst_check", "worst failing check", "")]


def render(rows: list[dict], before: dict[str, dict] | None = None) -> str:
    """The table (with a "before" column from another run's rows by name, when given) and the summary."""
    shown = []
    cols = COLS if not before else COLS[:1] + [("before", "before: status, validate", "")] + COLS[1:]
    for r in rows:
        r = dict(r)
        b = (before or {}).get(r["name"])
        if b is not None:
            r["before"] = f"{b['status']} {b['cost']:.4g}, {b['validate']}"
        if "probe_status" in r:
            r["probe"] = (f"{r['probe_status']} {r['probe_cost']:.4g}" + (
                f" (validate {r['probe_validate']})" if "probe_validate" in r else ""))
        if "tol_status" in r:
            r["tol"] = f"{r['tol_status']} n={r['tol_samples']} {r['tol_cost']:.4g} validate {r['tol_validate']}"
        shown.append(r)
    ok = sum(r.get("validated", False) for r in rows)
    summary = f"default strategy: {ok}/{len(rows)} validated optima"
    if before:
        was = [b for b in (before.get(r["name"]) for r in rows) if b is not None]
        summary += f" (before, on the {len(was)} problems it ran: {sum(b.get('validated', False) for b in was)})"
    fixed = sum(r.get("validated", False) or (r.get("tol_status") == "optimal" and r.get("tol_validate") == 0)
                for r in rows)
    summary += (f"\nwith error control ([time] tolerance = {REMEDY_TOLERANCE:g}) where validate failed an optimum: "
                f"{fixed}/{len(rows)} validated optima")
    return table(shown, cols) + f"\n\n{summary}\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="*", default=None, help="Run the problems whose name contains one of these.")
    ap.add_argument("--no-luxo", action="store_true", help="Skip the Luxo jumps (15-60 s each).")
    ap.add_argument("--no-probe", action="store_true", help="Do not probe the feasibility of failures.")
    ap.add_argument("--no-remedy", action="store_true", help="Do not solve again with error control the optima "
                    "validate fails (on a Luxo jump that takes minutes).")
    ap.add_argument("--name", default="family", help="Results file name under benchmarks/results/.")
    ap.add_argument("--before", type=Path, default=None, help="Another run's NAME.json: its status and verdict "
                    "shown beside each problem (e.g. the same script run on an older tree's sources).")
    ap.add_argument("--render", type=Path, default=None, help="Only render this run's NAME.json (with --before).")
    a = ap.parse_args(argv)
    before = None if a.before is None else {r["name"]: r for r in json.loads(a.before.read_text())["rows"]}
    if a.render is not None:
        data = json.loads(a.render.read_text())
        text = render(data["rows"], before)
        (RESULTS / f"{a.name}.txt").write_text(text)
        print(text)
        return 0
    cases = all_cases()
    if a.no_luxo:
        cases = [c for c in cases if c.family != "luxo"]
    if a.only:
        cases = [c for c in cases if any(s in c.name for s in a.only)]
    rows = []
    RESULTS.mkdir(exist_ok=True)

    def save() -> None:  # after every problem, so that an interrupted run keeps what it measured
        (RESULTS / f"{a.name}.json").write_text(json.dumps(
            {"meta": dict(when=time.strftime("%Y-%m-%d %H:%M:%S"), probe_scales=PROBE_SCALES), "rows": rows},
            indent=1, default=lambda o: o.item() if isinstance(o, np.generic) else str(o)))

    with tempfile.TemporaryDirectory(prefix="spacetime-family-") as tmp:
        for i, c in enumerate(cases):
            row = run_case(c, Path(tmp) / f"case{i:02d}", not a.no_probe, not a.no_remedy)
            rows.append(row)
            save()
            print(f"{c.name}: {row.get('status')} cost {row.get('cost', float('nan')):.5g} "
                  f"validate {row.get('validate')} {row.get('time', 0):.1f} s {row.get('worst_check', '')}"
                  + (f" | probe {row['probe_status']} {row['probe_cost']:.5g}" if "probe_status" in row else ""),
                  flush=True)
    text = render(rows, before)
    (RESULTS / f"{a.name}.txt").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
