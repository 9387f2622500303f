"""The editing page's session: one ``spacetime.Editor``, the latest frame, the current motion and status
the page polls, and the worker thread that runs the re-solves (the latest edit wins, a newer edit stops the
one running); ``viewer.editing`` serves it over HTTP."""

from __future__ import annotations

import json
import math
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from ..editor import Editor
from ..errors import SceneError
from ..export.frames import axes_of
from ..motion import Motion
from .data import view_data


#: the least time between two streamed iterates (seconds)
FRAME_S = 0.04
#: goal types shown as handles (an instant's pose or position)
HANDLE_TYPES = ("pose", "position")
MAX_BODY = 1 << 20


class EditError(Exception):
    """A request the editor cannot take: answered 400 with this message."""


def _json(obj: Any) -> bytes:
    return json.dumps(obj, allow_nan=False, separators=(",", ":")).encode()


def _finite(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


class EditSession:
    """One editor and the state the page sees: the latest frame, the current motion, the status, and the
    worker thread that runs the re-solves (latest edit wins). ``scene_path`` is where the edited scene is
    saved next to (``save``); ``frame_s`` the least time between two streamed iterates (``FRAME_S``)."""

    def __init__(self, editor: Editor, scene_path: str | Path | None = None, label: str = "edit",
                 frame_s: float = FRAME_S):
        self.editor = editor
        self.frame_s = float(frame_s)
        self.scene_path = None if scene_path is None else Path(scene_path).resolve()
        self.label = label
        self._cond = threading.Condition()
        self._solve_lock = threading.Lock()       # held by the worker while the editor is busy
        self._pending: dict | None = None
        self._accepted = 0                        # edits accepted so far
        self._done = 0                            # the last accepted edit whose solve has finished (or was skipped)
        self._running = False
        self._closed = False
        self.counts = {"edits": 0, "solves": 0, "stopped": 0, "skipped": 0, "retries": 0, "errors": 0}
        self._iter = {"iterations": 0, "objective": None, "violation": None}
        self._last_error: str | None = None
        self._frame = 0
        self._submitted: dict[int, float] = {}    # edit number -> when it was accepted (time.monotonic)
        self._current: tuple[int, float] | None = None  # the edit being solved, until its first frame is out
        #: per solved edit, seconds from its acceptance to its first new frame (iterate, preview or motion),
        #: what that frame was and when (time.monotonic): [(seconds, "iterate" | "preview" | "motion", t), ...]
        self.first_frames: list[tuple[float, str, float]] = []
        m = editor.motion
        self._publish_final(m)
        for ed in (editor, editor._preview):
            try:  # the solver variant with the iteration tap, built now rather than on the first drag
                if ed is not None and ed._cp.direct is None:
                    ed._cp.solver_variant(True, None, ed._warm)
                    if ed is editor and editor._preview is not None:  # (the settle's, after a preview)
                        ed._cp.solver_variant(True, None, ed._settle_warm)
            except Exception:  # (only an optimisation: the first edit builds it otherwise)
                pass
        self._worker = threading.Thread(target=self._work, name="spacetime-edit-solver", daemon=True)
        self._worker.start()

    # -- what the page reads ------------------------------------------------------------------------------
    def _duration(self) -> float:
        return float(self.motion.times[-1])

    def handles(self) -> list[dict]:
        """Every pose / position goal at an instant: name, type, time t, the sample i it sits on, value (the
        scene's coordinates), point (the view's: y-up), body (a pose goal's handle rides on the first body)
        and matrix (the 3x3 rotation from scene to view coordinates)."""
        m = self.motion
        axes = axes_of(m)
        T = self._duration()
        times = np.asarray(m.times, float)
        first = next(iter(m.bodies), None)
        out = []
        for goal in self.editor.problem.goals:
            if goal.kind not in HANDLE_TYPES or type(goal.when).__name__ != "At":
                continue
            at = goal.when.t
            t = {"start": 0.0, "end": T}.get(at, at) if isinstance(at, str) else float(at)
            i = int(np.argmin(np.abs(times - t)))
            value = [float(v) for v in np.atleast_1d(np.asarray(goal.value, float))]
            if goal.kind == "position":
                p = axes.point(np.array((value + [0.0, 0.0, 0.0])[:3]))
                body = getattr(goal, "body", None) or first
            else:
                body = first
                p = axes.point(np.asarray(m.bodies[first]["position"][i], float)) if first else np.zeros(3)
            out.append({"name": goal.name, "type": goal.kind, "t": t, "at": at, "i": i, "value": value,
                        "point": [round(float(x), 6) for x in p], "body": body,
                        "matrix": np.asarray(axes.matrix, float).tolist()})
        return out

    def status(self) -> dict:
        with self._cond:
            m = self.motion
            worst = m.violations[0] if m.violations else None
            return {
                "running": self._running, "pending": self._pending is not None,
                "accepted": self._accepted, "done": self._done, "frame": self._frame,
                "iterations": self._iter["iterations"], "objective": _finite(self._iter["objective"]),
                "violation": _finite(self._iter["violation"]),
                "motion": {"status": m.status, "objective": _finite(m.objective),
                           "max_violation": _finite(m.max_violation),
                           "worst": None if worst is None else {"term": worst.term, "time": worst.time,
                                                                "value": worst.value},
                           "iterations": m.solver.iterations if m.solver else None},
                "window": self.editor._window, "error": self._last_error, **self.counts,
                "preview": self.editor.stale, "preview_samples": self._preview_samples(),
                "first_frame_ms": None if not self.first_frames else 1e3 * self.first_frames[-1][0],
            }

    def _preview_samples(self) -> int | None:
        pv = self.editor._preview
        return None if pv is None else int(pv.problem.samples)

    def frame(self) -> bytes:
        return self._frame_bytes

    def motion_dict(self) -> bytes:
        with self._cond:
            m, cached = self.motion, self._motion_bytes
        if cached is None or cached[0] is not m:  # (built on first read: a drag's motions are mostly never read)
            cached = (m, _json(m.to_dict()))
            with self._cond:
                if self.motion is m:
                    self._motion_bytes = cached
        return cached[1]

    # -- edits --------------------------------------------------------------------------------------------
    def check_edit(self, body: Any) -> dict:
        """The edit a request asks for ({goal, value} or {goal, at}), checked against the goal, or EditError."""
        if not isinstance(body, dict):
            raise EditError('expected a JSON object {"goal": name, "value": [...]} or {"goal": name, "at": t}')
        handles = {h["name"]: h for h in self.handles()}
        name = body.get("goal")
        if name not in handles:
            names = ", ".join(repr(n) for n in handles) or "none"
            raise EditError(f"goal {name!r}: expected the name of one of the scene's pose or position goals at "
                            f"an instant ({names})")
        extra = set(body) - {"goal", "value", "at", "wait"}
        if extra:
            raise EditError(f"goal {name!r}: unknown field(s) {', '.join(sorted(extra))}; expected value or at")
        fields = {k: body[k] for k in ("value", "at") if k in body}
        if not fields:
            raise EditError(f"goal {name!r}: expected a value or an at")
        if "value" in fields:
            v, n = fields["value"], len(handles[name]["value"])
            number = lambda x: isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)  # noqa: E731
            if not isinstance(v, list) or len(v) != n or not all(number(x) for x in v):
                raise EditError(f"goal {name!r}.value: expected {n} finite numbers, got {v!r}")
        if "at" in fields:
            a, T = fields["at"], self._duration()
            ok = a in ("start", "end") or (isinstance(a, (int, float)) and not isinstance(a, bool)
                                           and math.isfinite(a) and 0.0 <= a <= T)
            if not ok:
                raise EditError(f"goal {name!r}.at: expected a time in seconds in [0, {T:g}], 'start' or 'end', "
                                f"got {a!r}")
        return {"goal": name, "fields": fields}

    def submit(self, edit: dict) -> int:
        """Queue a checked edit (``check_edit``); it replaces any edit still queued and stops a running
        solve. Returns its number."""
        with self._cond:
            if self._pending is not None:
                self.counts["skipped"] += 1
                self._done = max(self._done, self._pending["n"])  # (a skipped edit counts as finished)
            self._accepted += 1
            self.counts["edits"] += 1
            self._submitted = {self._accepted: time.monotonic()}
            self._pending = {**edit, "n": self._accepted}
            self._cond.notify_all()
            return self._accepted

    def wait(self, n: int | None = None, timeout: float = 60.0) -> bool:
        """Wait until edit ``n`` (default: every accepted edit) is finished; False on timeout."""
        end = time.monotonic() + timeout
        with self._cond:
            n = self._accepted if n is None else n
            while self._done < n:
                left = end - time.monotonic()
                if left <= 0:
                    return False
                self._cond.wait(left)
            return True

    def idle(self, timeout: float = 60.0) -> bool:
        end = time.monotonic() + timeout
        with self._cond:
            while self._running or self._pending is not None:
                left = end - time.monotonic()
                if left <= 0:
                    return False
                self._cond.wait(left)
            return True

    def window(self, body: Any) -> None:
        if body is None:
            self.editor.window(None)
            return
        if not isinstance(body, dict) or set(body) - {"t0", "t1"} or "t0" not in body:
            raise EditError('window: expected {"t0": seconds, "t1": seconds} or null')
        try:
            self.editor.window(body["t0"], body.get("t1"))
        except SceneError as exc:
            raise EditError(str(exc)) from None

    def default_save_path(self) -> Path:
        if self.scene_path is None:
            raise EditError("save: this editor has no scene file (it was made from a Problem)")
        return self.scene_path.with_name(self.scene_path.stem + "-edited.toml")

    def save(self, body: Any) -> Path:
        """Write the edited scene: ``body["path"]`` (relative paths are taken from the scene's folder) or
        STEM-edited.toml next to the scene. Never over the original scene file."""
        if body is not None and (not isinstance(body, dict) or set(body) - {"path"}):
            raise EditError('save: expected {"path": optional file name} or {}')
        raw = (body or {}).get("path")
        if raw is None:
            path = self.default_save_path()
        else:
            if not isinstance(raw, str) or not raw.strip():
                raise EditError(f"save.path: expected a file name, got {raw!r}")
            path = Path(raw).expanduser()
            if not path.is_absolute():
                path = (self.scene_path.parent if self.scene_path else Path.cwd()) / path
        path = path.resolve()
        if self.scene_path is not None and path == self.scene_path:
            raise EditError(f"save.path: {path} is the original scene; expected another file (the default is "
                            f"{self.default_save_path().name})")
        if not path.parent.is_dir():
            raise EditError(f"save.path: expected a file in an existing folder, {path.parent} is not one")
        with self._solve_lock:
            try:
                return self.editor.save(path)
            except SceneError as exc:
                raise EditError(str(exc)) from None

    # -- the worker ---------------------------------------------------------------------------------------
    def _first_frame(self, kind: str) -> None:
        """Record the latency of the edit being solved to its first frame (called with ``_cond`` held)."""
        if self._current is not None:
            now = time.monotonic()
            self.first_frames.append((now - self._current[1], kind, now))
            self._current = None

    def _publish_final(self, m: Motion) -> None:
        self.motion = m
        self._motion_bytes: tuple[Motion, bytes] | None = None
        self._frame_bytes = _json(view_data(m, self.label))
        self._frame = getattr(self, "_frame", 0) + 1
        if hasattr(self, "_current"):
            self._first_frame("motion")

    def _publish_preview(self, m: Motion) -> None:
        """The preview grid's motion, as a frame (not the motion)."""
        data = _json(view_data(m, self.label))
        with self._cond:
            self._frame_bytes = data
            self._frame += 1
            self._first_frame("preview")

    def _publish_iterate(self) -> None:
        """The solver's best iterate so far, as a frame (not the motion)."""
        cp = getattr(self.editor, "_active_cp", None) or self.editor._cp
        x = cp.best_iterate
        if x is None:
            return
        m = cp.motion(np.asarray(x, float), "iterating", self.motion.solver)
        m.scene = self.editor._raw if self.editor._raw is not None else m.scene
        data = _json(view_data(m, self.label))
        with self._cond:
            self._frame_bytes = data
            self._frame += 1
            self._first_frame("iterate")

    def _work(self) -> None:
        while True:
            with self._cond:
                while self._pending is None and not self._closed:
                    self._cond.wait()
                if self._closed:
                    return
                edit, self._pending = self._pending, None
                self._current = (edit["n"], self._submitted.get(edit["n"], time.monotonic()))
                self._running = True
                self._iter = {"iterations": 0, "objective": None, "violation": None}
                self._cond.notify_all()
            last = [-math.inf]  # (the first iterate past the start is streamed at once, then one per FRAME_S)

            def on_iterate(it) -> bool | None:
                with self._cond:
                    self._iter = {"iterations": it.iteration, "objective": it.objective, "violation": it.violation}
                    stale = self._pending is not None or self._closed
                if stale:
                    return False
                now = time.monotonic()
                if it.iteration >= 1 and now - last[0] >= self.frame_s:
                    last[0] = now
                    try:
                        self._publish_iterate()
                    except Exception:  # (a frame is a nicety; the solve goes on)
                        pass
                return None

            error, m = None, None
            preview = self.editor._preview is not None
            with self._solve_lock:
                try:
                    m = self.editor.set(edit["goal"], on_iterate=on_iterate, preview=preview, **edit["fields"])
                    with self._cond:
                        stale = self._pending is not None or self._closed
                    if preview:
                        # the preview grid's motion at once; the full grid only when no newer edit waits
                        if not stale:
                            self._publish_preview(m)
                            last[0] = -math.inf
                            m = self.editor.settle(on_iterate=on_iterate)
                        else:
                            m = self.editor.motion if not self.editor.stale else None
                        with self._cond:
                            stale = self._pending is not None or self._closed
                    if m is not None and m.status != "optimal" and not stale:
                        # a warm start tuned for small moves (mu_init 1e-6) can stall after a big one (a fast
                        # drag whose intermediate solves were all stopped): once more from the same motion,
                        # with IPOPT's own barrier start
                        self.counts["retries"] += 1
                        m = self.editor._solve_full(on_iterate, warm=False)
                except SceneError as exc:
                    error = str(exc)
                except Exception as exc:  # a solver crash must not kill the worker
                    error = f"{type(exc).__name__}: {exc}"
            with self._cond:
                self.counts["solves"] += 1
                stopped = m is None or ((self._pending is not None or self._closed) and m.status != "optimal")
                if error is not None:
                    self.counts["errors"] += 1
                    self._last_error = error
                elif stopped:
                    self.counts["stopped"] += 1
                else:
                    self._last_error = None
                    self._publish_final(m)
                self._done = max(self._done, edit["n"])
                self._current = None
                self._running = False
                self._cond.notify_all()

    def close(self) -> None:
        with self._cond:
            self._closed = True
            self._cond.notify_all()
