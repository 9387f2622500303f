"""Interactive editing (spacetime.Editor): from a new goal value to the optimal motion, warm.

For each scene: the Editor is set up (one default-strategy solve, the parametric NLP built and solved), then
the goal is moved MOVES times in small successive steps, and each ``ed.set(...)`` is timed from the call to
the optimal Motion it returns (parameter update, warm IPOPT solve, the Motion with its report): wall time,
and the process's CPU time (which a machine shared with other work does not inflate by preempting it). Against it,
in the same run, a cold solve of the same (edited) scene, COLD times: (a) ``spacetime.solve`` with the
scene's own strategy, its build included (what a user paid before the editor: edit the TOML, solve again),
and (b) the editor's own built solver from the default initial guess (the same NLP, no warm start).

Four tables:
1. warm moves: the particle and the cart-pole (the end goal moved 1 cm per move), the acrobot (the upright
   pose's elbow angle moved 0.01 rad per move, the shoulder angle with it so that the pose stays a balance
   the unactuated shoulder can hold at rest: 1.5 sin q1 + sin(q1 + q2) = 0).
2. luxo-jump on a 41-sample preview grid (``Editor(..., preview_samples=41)``): the landing moved 1 cm per
   move, each move solved on the preview only (``set(..., preview=True)``); after every 5th move (a drag
   ends) the full grid is solved warm from the preview (``settle()``), timed on its own.
3. a window: a 10 s particle motion (1001 samples), ``window(9, 10)`` and the end goal moved 1 cm per move,
   against the 1 s particle motion (101 samples, the same step) with the same moves and no window.
4. the edit server (``viewer.editing.EditServer`` in this process, edits POSTed over HTTP, one at a time):
   from the POST to the first new frame (a streamed iterate, the preview's motion or the new motion) made
   available to the page (``EditSession.first_frames``), over the same moves.

    python benchmarks/interactive.py [--moves 20] [--cold 3] [--only particle,acrobot,...]

Targets (issue 22): the particle under 5 ms, the cart-pole (101 samples, the goal moved 1 cm) under 30 ms,
the acrobot under 100 ms, luxo-jump under 300 ms on the preview grid and the physical motion within 2 s,
a 1 s window on a 10 s motion within 1.5x of a 1 s motion, the first streamed frame within 100 ms.
"""

from __future__ import annotations

import argparse
import gc
import http.client
import json
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _harness as H  # noqa: E402

import spacetime as st  # noqa: E402
from spacetime.io.scene import load_scene  # noqa: E402

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def step_by(dv):
    return lambda v, k: v + np.asarray(dv, float)


def acrobot_balance(v, k):
    """The elbow 0.01 rad further, the shoulder where the figure's centre of mass is above it."""
    q2 = v[1] + 0.01
    return np.array([np.pi + np.arctan2(-np.sin(q2), 1.5 + np.cos(q2)), q2])


CASES = [  # (label, scene, goal, next value per move)
    ("particle", EXAMPLES / "particle.toml", "b", step_by([0.01, 0.0])),
    ("cart-pole", EXAMPLES / "cartpole.toml", "upright", step_by([0.01, 0.0])),
    ("acrobot", EXAMPLES / "acrobot.toml", "upright", acrobot_balance),
]
LUXO = ("luxo-jump", EXAMPLES / "luxo-jump.toml", "landing pose", step_by([0.01, 0, 0, 0, 0, 0]))


def _ms(xs):
    return 1e3 * statistics.median(xs)


def moves(ed, goal, move, n, preview=False, settle_every=0):
    value = np.array(next(t.value for t in ed.problem.goals if t.name == goal), float)
    out = {"wall": [], "cpu": [], "iters": [], "ok": 0, "settle_wall": [], "settle_cpu": [], "settle_iters": [],
           "settle_ok": 0}
    for k in range(n):
        value = move(value, k)
        t, c = time.perf_counter(), time.process_time()
        m = ed.set(goal, value=value.tolist(), preview=preview)
        out["wall"].append(time.perf_counter() - t)
        out["cpu"].append(time.process_time() - c)
        out["iters"].append(m.solver.iterations)
        out["ok"] += m.status == "optimal"
        if settle_every and (k + 1) % settle_every == 0:
            t, c = time.perf_counter(), time.process_time()
            mf = ed.settle()
            out["settle_wall"].append(time.perf_counter() - t)
            out["settle_cpu"].append(time.process_time() - c)
            out["settle_iters"].append(mf.solver.iterations)
            out["settle_ok"] += mf.status == "optimal"
    out["value"], out["motion"] = value, m
    return out


def cold_solve(ed, sc):
    """One cold ``spacetime.solve`` of the editor's problem with the scene's strategy: (seconds, iterations)."""
    t = time.perf_counter()
    mc = st.solve(ed.problem, sc.solver, **sc.strategy)
    return time.perf_counter() - t, mc.solver.iterations


def colds(ed, sc, cold):
    d, di, b, bi = [], [], [], []
    for _ in range(cold):
        s, its = cold_solve(ed, sc)
        d.append(s)
        di.append(its)
        t = time.perf_counter()
        mb = ed._cp.solve()  # the editor's built NLP from the default guess, cold
        b.append(time.perf_counter() - t)
        bi.append(mb.solver.iterations)
    return d, di, b, bi


def latency(ed, goal, move, n) -> dict:
    """Edits POSTed to an EditServer over this editor, one at a time: POST to the first new frame."""
    from spacetime.viewer.editing import EditServer

    srv = EditServer(ed)
    srv.start()
    try:
        sess = srv.session
        value = np.array(next(t.value for t in ed.problem.goals if t.name == goal), float)
        lat, kinds, done = [], [], []
        conn = http.client.HTTPConnection("127.0.0.1", srv.port)
        for k in range(n):
            value = move(value, k)
            body = json.dumps({"goal": goal, "value": value.tolist()})
            before = len(sess.first_frames)
            t = time.monotonic()
            conn.request("POST", "/api/edit", body, {"Content-Type": "application/json",
                                                      "Host": f"127.0.0.1:{srv.port}"})
            r = conn.getresponse()
            r.read()
            assert r.status == 202, r.status
            assert sess.wait(timeout=600)
            done.append(time.monotonic() - t)
            if len(sess.first_frames) > before:
                lat.append(sess.first_frames[before][2] - t)
                kinds.append(sess.first_frames[before][1])
        conn.close()
    finally:
        srv.close()
    return {"first_frame_ms": _ms(lat), "first_frame_max_ms": 1e3 * max(lat), "done_ms": _ms(done),
            "first_kind": max(set(kinds), key=kinds.count), "frames": len(lat)}


def run(label, scene, goal, move, n, cold) -> dict:
    sc = load_scene(scene)
    t0 = time.perf_counter()
    ed = st.Editor(scene)
    setup = time.perf_counter() - t0
    r = moves(ed, goal, move, n)
    assert ed.stats["rebuilds"] == 0
    d, di, b, bi = colds(ed, sc, cold)
    warm = statistics.median(r["wall"])
    m = r["motion"]
    row = {
        "scene": label, "samples": ed.problem.samples, "moves": n, "optimal": r["ok"],
        "warm_ms": 1e3 * warm, "warm_min_ms": 1e3 * min(r["wall"]), "warm_max_ms": 1e3 * max(r["wall"]),
        "warm_cpu_ms": _ms(r["cpu"]), "warm_iters": statistics.median(r["iters"]), "setup_s": setup,
        "cold_solve_ms": _ms(d), "cold_solve_iters": statistics.median(di),
        "cold_built_ms": _ms(b), "cold_built_iters": statistics.median(bi),
        "ratio_solve": statistics.median(d) / warm, "ratio_built": statistics.median(b) / warm,
        "end_error": float(np.max(np.abs(m.q[-1] - r["value"]))),  # (every goal moved is at the end, on all of q)
    }
    row.update(latency(ed, goal, move, n))
    return row


def run_luxo(n, cold) -> dict:
    label, scene, goal, move = LUXO
    sc = load_scene(scene)
    t0 = time.perf_counter()
    ed = st.Editor(scene, preview_samples=41)
    setup = time.perf_counter() - t0
    r = moves(ed, goal, move, n, preview=True, settle_every=5)
    pv = ed._preview
    d, di = (list(x) for x in zip(*(cold_solve(ed, sc) for _ in range(cold)))) if cold else ([], [])
    t = time.perf_counter()
    mp = pv._cp.solve()  # the preview's built NLP from the default guess, cold
    cold_preview = time.perf_counter() - t
    m = ed.motion
    row = {
        "scene": label, "samples": ed.problem.n, "preview_samples": pv.problem.n, "moves": n,
        "optimal": r["ok"], "warm_ms": _ms(r["wall"]), "warm_min_ms": 1e3 * min(r["wall"]),
        "warm_max_ms": 1e3 * max(r["wall"]), "warm_cpu_ms": _ms(r["cpu"]), "warm_iters": statistics.median(r["iters"]),
        "settles": len(r["settle_wall"]), "settle_optimal": r["settle_ok"], "settle_ms": _ms(r["settle_wall"]),
        "settle_max_ms": 1e3 * max(r["settle_wall"]), "settle_cpu_ms": _ms(r["settle_cpu"]),
        "settle_iters": statistics.median(r["settle_iters"]), "setup_s": setup,
        "cold_solve_ms": _ms(d), "cold_solve_iters": statistics.median(di),
        "cold_preview_ms": 1e3 * cold_preview, "cold_preview_iters": mp.solver.iterations,
        "cold_preview_status": mp.status,
        "ratio_solve": statistics.median(d) / statistics.median(r["wall"]),
        "ratio_settle": statistics.median(d) / statistics.median(r["settle_wall"]),
        "end_error": float(np.max(np.abs(m.q[-1] - r["value"]))),
    }
    row.update(latency(ed, goal, move, min(n, 5)))
    return row


def run_window(n) -> dict:
    gc.collect()  # (the earlier cases' editors: their garbage is not this case's time)
    base = load_scene(EXAMPLES / "particle.toml").problem
    long = base.replaced(duration=10.0, samples=1001)
    ed_long, ed_short = st.Editor(long), st.Editor(base)
    ed_long.window(9.0, 10.0)
    rl, rs = {"wall": [], "cpu": [], "iters": [], "ok": 0}, {"wall": [], "cpu": [], "iters": [], "ok": 0}
    for k in range(n):  # interleaved, move by move: both see the same machine
        for ed, r in ((ed_long, rl), (ed_short, rs)):
            one = moves(ed, "b", step_by([0.01, 0.0]), 1)
            r["wall"] += one["wall"]
            r["cpu"] += one["cpu"]
            r["iters"] += one["iters"]
            r["ok"] += one["ok"]
            r["motion"] = one["motion"]
    t = time.perf_counter()
    st.solve(ed_long.problem)
    cold_long = time.perf_counter() - t
    wl, ws = statistics.median(rl["wall"]), statistics.median(rs["wall"])
    return {"scene": "particle 10 s, window [9, 10] s", "samples": long.samples, "moves": n, "optimal": rl["ok"],
            "warm_ms": 1e3 * wl, "warm_cpu_ms": _ms(rl["cpu"]), "warm_iters": statistics.median(rl["iters"]),
            "short_ms": 1e3 * ws, "short_cpu_ms": _ms(rs["cpu"]), "short_iters": statistics.median(rs["iters"]),
            "short_solver": rs["motion"].solver.name, "window_solver": rl["motion"].solver.name,
            "ratio_short": wl / ws, "ratio_short_cpu": statistics.median(rl["cpu"]) / statistics.median(rs["cpu"]),
            "cold_long_ms": 1e3 * cold_long, "ratio_cold": cold_long / wl}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--moves", type=int, default=20)
    ap.add_argument("--cold", type=int, default=3)
    ap.add_argument("--only", default="particle,cart-pole,acrobot,luxo-jump,window")
    args = ap.parse_args()
    only = set(args.only.split(","))
    rows = [run(*case, n=args.moves, cold=args.cold) for case in CASES if case[0] in only]
    luxo = [run_luxo(args.moves, cold=1)] if "luxo-jump" in only else []
    win = [run_window(args.moves)] if "window" in only else []
    load = os.getloadavg()
    cols = [("scene", "scene", ""), ("samples", "samples", "d"), ("optimal", "optimal", "d"),
            ("warm_ms", "warm median ms", ".2f"), ("warm_min_ms", "min ms", ".2f"), ("warm_max_ms", "max ms", ".2f"),
            ("warm_cpu_ms", "warm CPU ms", ".2f"),
            ("warm_iters", "warm iters", ".0f"), ("cold_solve_ms", "cold solve ms", ".1f"),
            ("cold_solve_iters", "its", ".0f"), ("ratio_solve", "cold/warm", ".1f"),
            ("cold_built_ms", "cold built ms", ".1f"), ("cold_built_iters", "its", ".0f"),
            ("ratio_built", "cold built/warm", ".1f"), ("end_error", "goal error", ".1e")]
    lcols = [("scene", "scene", ""), ("frames", "edits", "d"), ("first_frame_ms", "POST to first frame, median ms", ".1f"),
             ("first_frame_max_ms", "max ms", ".1f"), ("first_kind", "first frame (mostly)", ""),
             ("done_ms", "POST to solved, median ms", ".1f")]
    text = (f"spacetime.Editor: medians over {args.moves} successive moves (warm), cold medians over "
            f"{args.cold} solves in the same run (luxo-jump: 1)\n"
            f"cold solve = spacetime.solve of the edited scene with its own strategy, build included; "
            f"cold built = the editor's built NLP from the default guess\n"
            f"load average at the end: {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} ({os.cpu_count()} cores)\n\n")
    if rows:
        text += "1. warm moves\n\n" + H.table(rows, cols) + "\n\n"
    if luxo:
        pcols = [("scene", "scene", ""), ("samples", "samples", "d"), ("preview_samples", "preview", "d"),
                 ("optimal", "optimal", "d"), ("warm_ms", "preview median ms", ".1f"), ("warm_max_ms", "max ms", ".1f"),
                 ("warm_cpu_ms", "CPU ms", ".1f"), ("warm_iters", "its", ".0f"),
                 ("settle_optimal", "settled optimal", "d"), ("settles", "of", "d"),
                 ("settle_ms", "settle median ms", ".0f"), ("settle_max_ms", "max ms", ".0f"),
                 ("settle_cpu_ms", "CPU ms", ".0f"), ("settle_iters", "its", ".0f"),
                 ("cold_solve_ms", "cold solve ms", ".0f"), ("cold_solve_iters", "its", ".0f"),
                 ("ratio_solve", "cold/preview", ".0f"), ("ratio_settle", "cold/settle", ".1f"),
                 ("cold_preview_ms", "cold preview NLP ms", ".0f"), ("cold_preview_iters", "its", ".0f"),
                 ("end_error", "goal error", ".1e")]
        text += ("2. luxo-jump: moves on the 41-sample preview grid, the full grid settled after every 5th\n\n"
                 + H.table(luxo, pcols) + "\n\n")
    if win:
        wcols = [("scene", "scene", ""), ("samples", "samples", "d"), ("optimal", "optimal", "d"),
                 ("warm_ms", "window median ms", ".2f"), ("warm_cpu_ms", "CPU ms", ".2f"), ("warm_iters", "its", ".0f"),
                 ("window_solver", "solver", ""), ("short_ms", "1 s motion ms", ".2f"),
                 ("short_cpu_ms", "CPU ms", ".2f"), ("short_iters", "its", ".0f"), ("short_solver", "solver", ""),
                 ("ratio_short", "window/1 s", ".2f"), ("ratio_short_cpu", "CPU window/1 s", ".2f"),
                 ("cold_long_ms", "cold 10 s solve ms", ".0f"),
                 ("ratio_cold", "cold/window", ".1f")]
        text += "3. a 1 s window on a 10 s motion\n\n" + H.table(win, wcols) + "\n\n"
    if rows or luxo:
        text += "4. the edit server: POST to the first new frame\n\n" + H.table(rows + luxo, lcols) + "\n"
    print(text)
    (H.RESULTS / "interactive.txt").write_text(text)
    H.write("interactive", rows + luxo + win, {"moves": args.moves, "cold": args.cold, "loadavg": load})


if __name__ == "__main__":
    main()
