"""The editing page's server (`spacetime edit SCENE`): the viewer's page plus a few JSON endpoints, on
127.0.0.1 only, over one ``spacetime.Editor`` (the scene solved once, its solver kept built).

URLs (everything else is a 404; the static files come from the viewer's own fixed table):

    GET  /                         the editing page (static/edit.html, which runs static/viewer.js)
    GET  /api/motions.json         [{"id": 0, "label": ...}], as the viewer's
    GET  /api/motion/0.json        the latest frame in the viewer's format (viewer/data.py): the current
                                   motion, or the solver's latest iterate while a re-solve runs
    GET  /api/edit/motion.json     the current motion as motion.json holds it (``Motion.to_dict``)
    GET  /api/edit/handles.json    every pose / position goal at an instant: name, type, time, value, the
                                   sample it sits on, and its point in the view (y-up, metres)
    GET  /api/edit/status.json     running, iterations, objective, worst violation by name, counters, and
                                   ``frame`` (a number that grows with every new /api/motion/0.json)
    POST /api/edit                 {"goal": name, "value": [...]} or {"goal": name, "at": t}; optional
                                   "wait": true answers when the re-solve is done, with the status and the
                                   motion (the viewer's format), else 202 at once
    POST /api/edit/window          {"t0": a, "t1": b} or null (lifts it): later re-solves touch only [a, b]
    POST /api/edit/save            {"path": optional}: writes the edited scene, by default next to the
                                   original as STEM-edited.toml; never over the original

Re-solves run in one worker thread; the latest edit wins: an edit that arrives while a solve runs stops it
at its next iteration (the solver's ``on_iterate`` returns False) and edits queued behind it are skipped,
so only the newest is solved. A stopped solve is never shown as the motion and never becomes a warm start.
A warm re-solve of the latest edit that does not reach an optimum is retried once from the same start
without the warm-start options (``counts["retries"]``).
While a solve runs, its best iterate so far (least violation, then objective) is published as a frame at
most every ``FRAME_S`` seconds. A bad edit (unknown goal, a field other than value / at, a value of the
wrong size) is a 400 with a message that names the goal and the field. POSTs must carry JSON
(``Content-Type: application/json``) and every request a Host header naming this server, so a page from
elsewhere cannot drive it.
"""

from __future__ import annotations

import json
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler
from pathlib import Path
from urllib.parse import urlsplit

from ..editor import Editor
from .server import STATIC, TYPES, LoopbackServer, build_routes, send
from .session import FRAME_S, MAX_BODY, EditError, EditSession, _json  # noqa: F401 (FRAME_S: re-exported)


def _handler(session: EditSession, files: dict[str, Path], quiet: bool, port_of):
    def hosts() -> set[str]:
        p = port_of()
        return {f"127.0.0.1:{p}", f"localhost:{p}"}

    class Handler(BaseHTTPRequestHandler):
        server_version = "spacetime-editor"
        disable_nagle_algorithm = True  # (headers and body are two writes: no 40 ms wait between them)

        def _send(self, code: int, data: bytes, ctype: str = TYPES[".json"], body: bool = True) -> None:
            send(self, code, data, ctype, body)

        def _error(self, code: int, message: str) -> None:
            self._send(code, _json({"error": message}))

        def _path(self) -> str | None:
            if self.headers.get("Host") not in hosts():
                self._error(HTTPStatus.FORBIDDEN, "this editor answers only requests addressed to 127.0.0.1")
                return None
            return urlsplit(self.path).path if self.path.startswith("/") else ""

        def _get(self, body: bool) -> None:
            path = self._path()
            if path is None:
                return
            if path in files:
                f = files[path]
                self._send(HTTPStatus.OK, f.read_bytes(), TYPES.get(f.suffix, "application/octet-stream"), body)
                return
            blob = {
                "/api/motions.json": lambda: _json([{"id": 0, "label": session.label}]),
                "/api/motion/0.json": session.frame,
                "/api/edit/motion.json": session.motion_dict,
                "/api/edit/handles.json": lambda: _json(session.handles()),
                "/api/edit/status.json": lambda: _json(session.status()),
            }.get(path)
            if blob is None:
                self._error(HTTPStatus.NOT_FOUND, "not part of this editor")
                return
            self._send(HTTPStatus.OK, blob(), body=body)

        def do_GET(self) -> None:  # noqa: N802
            self._get(True)

        def do_HEAD(self) -> None:  # noqa: N802
            self._get(False)

        def do_POST(self) -> None:  # noqa: N802
            path = self._path()
            if path is None:
                return
            if path not in ("/api/edit", "/api/edit/window", "/api/edit/save"):
                self._error(HTTPStatus.NOT_FOUND, "not part of this editor")
                return
            if (self.headers.get("Content-Type") or "").split(";")[0].strip() != "application/json":
                self._error(HTTPStatus.UNSUPPORTED_MEDIA_TYPE, "expected a JSON body (Content-Type: application/json)")
                return
            try:
                n = int(self.headers.get("Content-Length") or 0)
            except ValueError:
                n = -1
            if not 0 <= n <= MAX_BODY:
                self._error(HTTPStatus.BAD_REQUEST, "expected a Content-Length up to 1 MiB")
                return
            try:
                body = json.loads(self.rfile.read(n) or b"null")
            except ValueError as exc:
                self._error(HTTPStatus.BAD_REQUEST, f"expected a JSON body: {exc}")
                return
            try:
                if path == "/api/edit":
                    edit = session.check_edit(body)
                    k = session.submit(edit)
                    if body.get("wait"):
                        session.wait(k)
                        st = session.status()
                        self._send(HTTPStatus.OK, b'{"edit":%d,"status":%s,"motion":%s}'
                                   % (k, _json(st), session.frame()))
                    else:
                        self._send(HTTPStatus.ACCEPTED, _json({"edit": k}))
                elif path == "/api/edit/window":
                    session.window(body)
                    self._send(HTTPStatus.OK, _json({"window": session.editor._window}))
                else:
                    self._send(HTTPStatus.OK, _json({"path": str(session.save(body))}))
            except EditError as exc:
                self._error(HTTPStatus.BAD_REQUEST, str(exc))

        def _refuse(self) -> None:
            self._error(HTTPStatus.METHOD_NOT_ALLOWED, "GET, HEAD or POST only")

        do_PUT = do_DELETE = do_PATCH = do_OPTIONS = _refuse  # noqa: N815

        def log_message(self, fmt: str, *args) -> None:
            if not quiet:
                super().log_message(fmt, *args)

    return Handler


class EditServer(LoopbackServer):
    """The editing page's server on 127.0.0.1: ``url``, ``session``, ``close()``; a context manager.
    ``scene`` is a scene file path (solved here) or an ``Editor`` already made (then ``scene_path`` names
    its file, for ``save``). ``preview_samples`` gives a scene file's editor a preview grid
    (``Editor(..., preview_samples=N)``): a drag's edits are solved on it and shown at once, and the full grid
    is solved, warm from the preview, when no newer edit waits. ``frame_s``: the least time between two
    streamed iterates."""

    thread_name = "spacetime-editor"

    def __init__(self, scene: str | Path | Editor, port: int = 0, quiet: bool = True, three: Path | None = None,
                 scene_path: str | Path | None = None, preview_samples: int | None = None,
                 frame_s: float = FRAME_S):
        routes = build_routes([], three)      # the viewer's static table (page assets, three.js)
        files = dict(routes.files)
        files["/"] = STATIC / "edit.html"
        if isinstance(scene, Editor):
            editor, path = scene, scene_path
        else:
            editor, path = Editor(scene, preview_samples=preview_samples), scene
        label = Path(path).stem if path is not None else "edit"
        self.session = EditSession(editor, path, label, frame_s)
        self._listen(port, _handler(self.session, files, quiet, lambda: self.port))

    def close(self) -> None:
        self.session.close()
        super().close()
