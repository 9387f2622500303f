"""The editing page's server (spacetime edit): an edit re-solves and the goal holds, stale edits are superseded,
save writes a scene `spacetime check` accepts (never over the original), windows hold the motion outside
them, bad edits are 400s that name the goal, and nothing is served beyond 127.0.0.1."""

import dataclasses
import http.client
import json
import shutil
import socket
import time
import tomllib

import numpy as np
import pytest

from conftest import ROOT
from spacetime.editor import Editor
from spacetime.solver.solve import Iterate
from spacetime.viewer.editing import EditServer


@pytest.fixture
def scene(tmp_path):
    p = tmp_path / "particle.toml"
    shutil.copy(ROOT / "examples" / "particle.toml", p)
    return p


@pytest.fixture
def server(scene, fake_three):
    with EditServer(scene, three=fake_three) as s:
        yield s


def _req(s, method, path, body=..., headers=None):
    c = http.client.HTTPConnection("127.0.0.1", s.port, timeout=60)
    h = {"Content-Type": "application/json"} if body is not ... else {}
    c.request(method, path, None if body is ... else json.dumps(body), {**h, **(headers or {})})
    r = c.getresponse()
    data = r.read()
    return r.status, (json.loads(data) if r.getheader("Content-Type") == "application/json" else data)


def test_edit_holds_the_goal_in_the_returned_motion(server):
    code, handles = _req(server, "GET", "/api/edit/handles.json")
    assert code == 200 and {h["name"] for h in handles} == {"a", "b"}
    b = next(h for h in handles if h["name"] == "b")
    assert b["t"] == pytest.approx(1.0) and b["value"] == [1.0, 0.0] and b["point"] == [1.0, 0.0, 0.0]
    code, r = _req(server, "POST", "/api/edit", {"goal": "b", "value": [1.3, 0.4], "wait": True})
    assert code == 200, r
    assert r["status"]["motion"]["status"] == "optimal" and r["status"]["motion"]["worst"] is None
    assert r["motion"]["q"][-1] == pytest.approx([1.3, 0.4], abs=1e-6)        # the viewer's frame
    code, m = _req(server, "GET", "/api/edit/motion.json")                       # motion.json's form
    assert m["status"] == "optimal" and m["q"][-1] == pytest.approx([1.3, 0.4], abs=1e-9)
    assert m["q"][0] == pytest.approx([0.0, 0.0], abs=1e-9)                      # the other goal holds too
    code, h2 = _req(server, "GET", "/api/edit/handles.json")
    assert next(h for h in h2 if h["name"] == "b")["value"] == pytest.approx([1.3, 0.4])
    # moved in time: the goal holds at its new instant
    code, r = _req(server, "POST", "/api/edit", {"goal": "b", "at": 0.5, "wait": True})
    assert code == 200 and r["status"]["motion"]["status"] == "optimal"
    t = np.asarray(r["motion"]["times"])
    assert np.asarray(r["motion"]["q"])[np.argmin(abs(t - 0.5))] == pytest.approx([1.3, 0.4], abs=1e-6)


class _SlowEditor(Editor):
    """A particle editor whose re-solve first 'iterates' for a while, honouring on_iterate's stop."""

    def set(self, name, *, on_iterate=None, **fields):
        for k in range(100):
            if on_iterate is not None and on_iterate(Iterate(k, 0.0, 1.0)) is False:
                return dataclasses.replace(self.motion, status="stopped")
            time.sleep(0.01)
        return super().set(name, on_iterate=on_iterate, **fields)


def test_stale_edits_are_superseded(scene, fake_three):
    with EditServer(_SlowEditor(scene), three=fake_three, scene_path=scene) as s:
        ses = s.session
        values = [[1.0 + 0.1 * k, 0.05 * k] for k in range(1, 5)]
        ses.submit(ses.check_edit({"goal": "b", "value": values[0]}))
        deadline = time.monotonic() + 5
        while not ses.status()["running"] and time.monotonic() < deadline:
            time.sleep(0.002)
        for v in values[1:]:
            ses.submit(ses.check_edit({"goal": "b", "value": v}))
        assert ses.idle(timeout=30)
        st = ses.status()
        assert st["edits"] == 4 and st["done"] == 4
        assert st["stopped"] >= 1 and st["skipped"] >= 1 and st["solves"] <= 3   # the stale ones never ran out
        assert st["motion"]["status"] == "optimal"
        assert ses.motion.q[-1] == pytest.approx(values[-1], abs=1e-9)           # the latest edit won
        code, m = _req(s, "GET", "/api/edit/motion.json")
        assert m["q"][-1] == pytest.approx(values[-1], abs=1e-9)


class _StallingEditor(Editor):
    """A particle editor whose warm re-solve reports a stall (the motion is right, the status is not)."""

    def set(self, name, *, on_iterate=None, **fields):
        return dataclasses.replace(super().set(name, on_iterate=on_iterate, **fields), status="iteration_limit")


def test_a_stalled_warm_solve_is_retried_once_from_the_same_start(scene, fake_three):
    with EditServer(_StallingEditor(scene), three=fake_three, scene_path=scene) as s:
        code, r = _req(s, "POST", "/api/edit", {"goal": "b", "value": [1.1, 0.2], "wait": True})
        assert r["status"]["retries"] == 1 and r["status"]["motion"]["status"] == "optimal"
        assert r["motion"]["q"][-1] == pytest.approx([1.1, 0.2], abs=1e-6)
        assert s.session.editor.motion.status == "optimal"


def test_iterates_stream_while_a_solve_runs(tmp_path, fake_three):
    for f in ("cartpole.toml", "cartpole.xml"):
        shutil.copy(ROOT / "examples" / f, tmp_path / f)
    with EditServer(tmp_path / "cartpole.toml", three=fake_three, frame_s=0.0) as s:
        before = s.session.status()["frame"]
        code, r = _req(s, "POST", "/api/edit", {"goal": "upright", "value": [1.3, np.pi], "wait": True})
        st = r["status"]
        assert st["motion"]["status"] == "optimal" and st["motion"]["iterations"] > 1
        assert st["frame"] - before > 1           # iterates were published before the final motion
        assert r["motion"]["q"][-1] == pytest.approx([1.3, np.pi], abs=1e-6)


def test_save_writes_a_scene_check_accepts_never_the_original(server, scene):
    from typer.testing import CliRunner

    from spacetime.cli import app

    original = scene.read_bytes()
    _req(server, "POST", "/api/edit", {"goal": "b", "value": [1.2, 0.1], "wait": True})
    code, r = _req(server, "POST", "/api/edit/save", {})
    assert code == 200 and r["path"] == str(scene.with_name("particle-edited.toml").resolve())
    res = CliRunner().invoke(app, ["check", r["path"]])
    assert res.exit_code == 0, res.output
    saved = tomllib.loads(scene.with_name("particle-edited.toml").read_text())
    assert next(c for c in saved["constraint"] if c["name"] == "b")["value"] == [1.2, 0.1]
    code, r = _req(server, "POST", "/api/edit/save", {"path": "particle.toml"})
    assert code == 400 and "original scene" in r["error"]
    code, r = _req(server, "POST", "/api/edit/save", {"path": str(scene)})
    assert code == 400
    assert scene.read_bytes() == original
    code, r = _req(server, "POST", "/api/edit/save", {"path": "other.toml"})
    assert code == 200 and (scene.parent / "other.toml").is_file()


def test_window_holds_the_motion_outside_it(server):
    before = np.asarray(server.session.motion.q).copy()
    t = np.asarray(server.session.motion.times)
    code, r = _req(server, "POST", "/api/edit/window", {"t0": 0.5, "t1": 1.0})
    assert code == 200 and r["window"] == [0.5, 1.0]
    code, r = _req(server, "POST", "/api/edit", {"goal": "b", "value": [1.2, 0.2], "wait": True})
    q = np.asarray(r["motion"]["q"])
    assert r["status"]["motion"]["status"] == "optimal" and q[-1] == pytest.approx([1.2, 0.2], abs=1e-6)
    assert np.array_equal(np.asarray(server.session.motion.q)[t < 0.5 - 1e-9], before[t < 0.5 - 1e-9])
    assert _req(server, "POST", "/api/edit/window", None)[1]["window"] is None
    code, r = _req(server, "POST", "/api/edit/window", {"t0": 0.8, "t1": 0.2})
    assert code == 400 and "window" in r["error"]


def test_bad_edits_are_400_with_a_clear_message(server):
    code, r = _req(server, "POST", "/api/edit", {"goal": "nope", "value": [1, 2]})
    assert code == 400 and "goal 'nope'" in r["error"] and "'a', 'b'" in r["error"]
    code, r = _req(server, "POST", "/api/edit", {"goal": "b", "value": [1, 2, 3]})
    assert code == 400 and "goal 'b'.value" in r["error"] and "2 finite numbers" in r["error"]
    code, r = _req(server, "POST", "/api/edit", {"goal": "b", "at": 7.0})
    assert code == 400 and "goal 'b'.at" in r["error"]
    code, r = _req(server, "POST", "/api/edit", {"goal": "b", "mass": 2})
    assert code == 400 and "mass" in r["error"]
    code, r = _req(server, "POST", "/api/edit", "b")
    assert code == 400
    assert server.session.status()["edits"] == 0                      # nothing was queued
    assert server.session.motion.q[-1] == pytest.approx([1.0, 0.0], abs=1e-9)


def test_served_on_loopback_only_and_nothing_beyond_its_table(server):
    assert server.httpd.server_address[0] == "127.0.0.1"
    assert _req(server, "GET", "/")[0] == 200
    assert _req(server, "GET", "/static/edit.js")[0] == 200
    for path in ("/../pyproject.toml", "/static/../../editor.py", "/api/edit/../../etc/passwd", "/api/motion/1.json"):
        assert _req(server, "GET", path)[0] == 404, path
    assert _req(server, "PUT", "/api/edit", {"goal": "b"})[0] == 405
    # a page from elsewhere cannot drive it: another Host is refused, a form post (not JSON) too
    assert _req(server, "GET", "/api/edit/status.json", headers={"Host": "evil.example"})[0] == 403
    c = http.client.HTTPConnection("127.0.0.1", server.port, timeout=10)
    c.request("POST", "/api/edit", "goal=b", {"Content-Type": "application/x-www-form-urlencoded"})
    assert c.getresponse().status == 415
    # not reachable on another address of this machine
    try:
        ip = socket.gethostbyname(socket.gethostname())
    except OSError:
        ip = "127.0.0.1"
    if not ip.startswith("127."):
        with pytest.raises(OSError):
            socket.create_connection((ip, server.port), timeout=2).close()


def test_cli_edit_bad_scene_exits_2(tmp_path):
    from typer.testing import CliRunner

    from spacetime.cli import app

    bad = tmp_path / "bad.toml"
    bad.write_text('[character]\ntype = "particle"\nmass = -1\n')
    r = CliRunner().invoke(app, ["edit", str(bad), "--no-browser"])
    assert r.exit_code == 2 and "bad.toml" in r.output and "Traceback" not in r.output


def test_cli_edit_serves_the_scene_and_stops_on_ctrl_c(scene):
    import os
    import re
    import signal
    import subprocess
    import sys

    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    p = subprocess.Popen([sys.executable, "-m", "spacetime.cli", "edit", str(scene), "--no-browser"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                         # SIGINT as a terminal delivers it, also when the suite runs as a background job
                         # (which starts its children with SIGINT ignored)
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        line = p.stdout.readline()
        m = re.search(r"http://127\.0\.0\.1:(\d+)/", line)
        assert m, line + p.stderr.read()
        port = int(m.group(1))
        c = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
        c.request("POST", "/api/edit", json.dumps({"goal": "b", "value": [0.9, -0.1], "wait": True}),
                  {"Content-Type": "application/json"})
        r = json.loads(c.getresponse().read())
        assert r["status"]["motion"]["status"] == "optimal"
        assert r["motion"]["q"][-1] == pytest.approx([0.9, -0.1], abs=1e-6)
        p.send_signal(signal.SIGINT)
        assert p.wait(timeout=20) == 0
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()


def test_with_a_preview_grid_the_preview_is_the_first_frame_and_the_full_grid_the_motion(scene, fake_three):
    with EditServer(Editor(scene, preview_samples=21), three=fake_three, scene_path=scene) as s:
        code, out = _req(s, "POST", "/api/edit", {"goal": "b", "value": [1.2, 0.1], "wait": True})
        assert code == 200
        st = out["status"]
        assert st["preview_samples"] == 21 and st["preview"] is False and st["motion"]["status"] == "optimal"
        first = s.session.first_frames[-1]
        assert first[1] == "preview" and st["first_frame_ms"] == pytest.approx(1e3 * first[0])
        assert len(out["motion"]["times"]) == 101  # the last frame: the settled full-grid motion
        code, m = _req(s, "GET", "/api/edit/motion.json")
        assert len(m["q"]) == 101 and m["q"][-1] == pytest.approx([1.2, 0.1], abs=1e-8)


def test_every_solved_edit_records_its_first_frame(server):
    ses = server.session
    for k in range(1, 4):
        code, out = _req(server, "POST", "/api/edit", {"goal": "b", "value": [1.0 + 0.01 * k, 0.0], "wait": True})
        assert code == 200
    assert len(ses.first_frames) == 3
    assert all(kind == "motion" and 0 < dt < 60 for dt, kind, _ in ses.first_frames)  # (a KKT solve: no iterates)
    assert out["status"]["first_frame_ms"] == pytest.approx(1e3 * ses.first_frames[-1][0])


def test_cli_edit_refuses_a_preview_grid_too_small_before_solving(tmp_path):
    """``spacetime edit SCENE --preview N``: N below 3 is a usage error naming the flag (exit 2), nothing served."""
    from typer.testing import CliRunner

    from spacetime.cli import app

    r = CliRunner().invoke(app, ["edit", str(ROOT / "examples" / "particle.toml"), "--preview", "2", "--no-browser"])
    assert r.exit_code == 2 and "--preview" in r.output and "at least 3" in r.output, r.output
