"""The viewer's web server: Python's own ThreadingHTTPServer on 127.0.0.1, read-only, a fixed set of URLs.

What it serves is decided when it starts, never from the request: a table maps each URL to one file (the
page's own assets, and three.js: the copy inside the package, or the project's node_modules) or to one
motion's data, already in memory. A request for anything else, whatever its dots, slashes or escapes, is a
404: no path outside that table can be reached. There is no write endpoint (other methods answer 405).
"""

from __future__ import annotations

import json
import os
import threading
from dataclasses import dataclass
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from urllib.parse import urlsplit

from ..motion import Motion
from .data import view_data

STATIC = Path(__file__).parent / "static"
# where a built wheel carries its copy of three.js (setup.py copies THREE_FILES there from node_modules/three)
BUNDLED_THREE = Path(__file__).parent / "three"
# three.js files the page imports (the import map in index.html points "three" and "three/addons/" here)
THREE_FILES = {
    "three.module.js": "build/three.module.js",
    "three.core.js": "build/three.core.js",
    "addons/controls/OrbitControls.js": "examples/jsm/controls/OrbitControls.js",
}
TYPES = {".html": "text/html; charset=utf-8", ".js": "text/javascript; charset=utf-8",
         ".css": "text/css; charset=utf-8", ".json": "application/json", ".png": "image/png",
         ".svg": "image/svg+xml"}


class ViewerError(Exception):
    pass


def find_three() -> Path:
    """The first three package folder that holds three.js's files: $SPACETIME_THREE, the copy inside this
    package (a built wheel), node_modules/three in the nearest folder above this package or the cwd (a
    checkout, as `npm ci` left it). Raises ViewerError when none does."""
    env = os.environ.get("SPACETIME_THREE")
    candidates = ([Path(env)] if env else []) + [BUNDLED_THREE]
    for start in (Path(__file__).resolve(), Path.cwd().resolve()):
        candidates += [p / "node_modules" / "three" for p in start.parents]
    for c in candidates:
        if (c / THREE_FILES["three.module.js"]).is_file():
            return c
    where = f"SPACETIME_THREE={env}, " if env else ""
    raise ViewerError(f"three.js not found (no {THREE_FILES['three.module.js']} in {where}the package or "
                      "node_modules/three): run `make setup`, which runs `npm ci`, or point SPACETIME_THREE at a "
                      "three package folder")


@dataclass
class Routes:
    files: dict[str, Path]      # URL path -> file on disk
    blobs: dict[str, bytes]     # URL path -> bytes in memory

    def get(self, url_path: str) -> tuple[bytes, str] | None:
        if url_path in self.blobs:
            return self.blobs[url_path], TYPES[".json"]
        f = self.files.get(url_path)
        if f is None:
            return None
        return f.read_bytes(), TYPES.get(f.suffix, "application/octet-stream")


def build_routes(motions: list[tuple[str, Motion]], three: Path | None = None) -> Routes:
    three = three or find_three()
    files = {"/": STATIC / "index.html"}
    for f in sorted(STATIC.iterdir()):
        if f.is_file():
            files[f"/static/{f.name}"] = f
    for url, rel in THREE_FILES.items():
        files[f"/vendor/three/{url}"] = three / rel
    blobs = {"/api/motions.json": json.dumps([{"id": i, "label": lab} for i, (lab, _) in enumerate(motions)]).encode()}
    for i, (label, m) in enumerate(motions):
        blobs[f"/api/motion/{i}.json"] = json.dumps(view_data(m, label), allow_nan=False,
                                                    separators=(",", ":")).encode()
    return Routes(files, blobs)


def send(handler: BaseHTTPRequestHandler, code: int, data: bytes, ctype: str, body: bool = True) -> None:
    """Answer ``handler``'s request with ``data`` as ``ctype``: never cached, never content-sniffed; the body
    only when ``body`` (False for HEAD)."""
    handler.send_response(code)
    handler.send_header("Content-Type", ctype)
    handler.send_header("Content-Length", str(len(data)))
    handler.send_header("Cache-Control", "no-store")
    handler.send_header("X-Content-Type-Options", "nosniff")
    handler.end_headers()
    if body:
        handler.wfile.write(data)


def _handler(routes: Routes, quiet: bool):
    class Handler(BaseHTTPRequestHandler):
        server_version = "spacetime-viewer"

        def _answer(self, body: bool) -> None:
            # Only the path decides; it is compared as sent (no unquoting, no normalising), so "/../",
            # "%2e%2e" or "//etc/passwd" simply match nothing.
            path = urlsplit(self.path).path if self.path.startswith("/") else None
            hit = routes.get(path) if path is not None else None
            if hit is None:
                self.send_error(HTTPStatus.NOT_FOUND, "not part of this viewer")
                return
            data, ctype = hit
            send(self, HTTPStatus.OK, data, ctype, body)

        def do_GET(self) -> None:  # noqa: N802
            self._answer(True)

        def do_HEAD(self) -> None:  # noqa: N802
            self._answer(False)

        def _refuse(self) -> None:
            self.send_error(HTTPStatus.METHOD_NOT_ALLOWED, "this viewer is read-only")

        do_POST = do_PUT = do_DELETE = do_PATCH = do_OPTIONS = _refuse  # noqa: N815

        def log_message(self, fmt: str, *args) -> None:
            if not quiet:
                super().log_message(fmt, *args)

    return Handler


class LoopbackServer:
    """A threading HTTP server on 127.0.0.1 (``port`` 0: a free one): ``url``, ``start()`` (serve in a daemon
    thread), ``serve_forever()`` (in this one), ``close()``; usable as a context manager."""

    thread_name = "spacetime-server"

    def _listen(self, port: int, handler) -> None:
        self.httpd = ThreadingHTTPServer(("127.0.0.1", port), handler)
        self.httpd.daemon_threads = True
        self.port = self.httpd.server_address[1]
        self.url = f"http://127.0.0.1:{self.port}/"
        self._thread: threading.Thread | None = None

    def start(self):
        self._thread = threading.Thread(target=self.httpd.serve_forever, kwargs={"poll_interval": 0.05},
                                        name=self.thread_name, daemon=True)
        self._thread.start()
        return self

    def serve_forever(self) -> None:
        self.httpd.serve_forever()

    def close(self) -> None:
        self.httpd.shutdown() if self._thread else None
        self.httpd.server_close()

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()


class ViewerServer(LoopbackServer):
    """A running viewer of one or more motions (read-only: a fixed table of URLs)."""

    thread_name = "spacetime-viewer"

    def __init__(self, motions: list[tuple[str, Motion]], port: int = 0, quiet: bool = True,
                 three: Path | None = None):
        self._listen(port, _handler(build_routes(motions, three), quiet))


def has_display() -> bool:
    """Whether opening a browser could show anything (a desktop session, not a headless box or CI)."""
    import sys

    if sys.platform in ("darwin", "win32"):
        return not os.environ.get("CI")
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")) and not os.environ.get("CI")
