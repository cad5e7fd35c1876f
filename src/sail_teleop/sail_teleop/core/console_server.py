"""The teacher's web console over HTTP, standard library only: the page, a live stream, the keys.

``ConsoleServer(state, on_key, host, port)`` serves, from a thread of its own (one more per request):

- ``GET /``: the page (``sail_teleop/web/console.html`` and ``console.js``: plain HTML, JS and canvas,
  nothing fetched from anywhere else: the Content-Security-Policy allows this origin only);
- ``GET /events``: Server-Sent Events, one ``data:`` line of JSON per update (``ConsoleState.update``,
  at most ``update_rate_hz`` a second, the first one with everything), a comment line every few
  seconds while nothing changes, so that a closed page is noticed and its thread ends;
- ``GET /state``: the whole state as one JSON document (for polling and tools);
- ``POST /key`` with ``{"key": <KeyboardEvent.key>}`` (``Content-Type: application/json``): the key
  name (``key_name``) goes to ``on_key``; the answer is ``{"published": <name or null>}``.

Only requests that name this server in ``Host`` are answered when it listens on a loopback
address (no other site can reach it through a rebound DNS name), and ``POST /key`` needs a JSON
content type and, when the browser sends ``Origin``, this server's own: a page of another site
cannot steer the boat. A page that closes only ends its own stream.
"""

from __future__ import annotations

from collections.abc import Callable
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources
import json
import socket
import threading
import time

from sail_teleop.core.console import ConsoleState, key_name

PAGES = {"/": ("console.html", "text/html; charset=utf-8"), "/console.js": ("console.js", "text/javascript")}
CSP = "default-src 'self'; img-src 'self' data:; style-src 'self' 'unsafe-inline'"
KEEPALIVE_S = 2.0  # a comment line this often while nothing changes: a write to a closed page fails
MAX_BODY = 1024
LOOPBACK = ("127.0.0.1", "localhost", "::1")


def page_file(name: str) -> bytes:
    return resources.files("sail_teleop").joinpath("web", name).read_bytes()


class _Server(ThreadingHTTPServer):
    daemon_threads = True  # a page's open stream never keeps the process alive
    console: ConsoleServer


class _Server6(_Server):
    address_family = socket.AF_INET6


class ConsoleServer:
    """Serves the console of ``state``; ``on_key(name)`` is called (on a server thread) for each key."""

    def __init__(self, state: ConsoleState, on_key: Callable[[str], None], host: str = "127.0.0.1", port: int = 0,
                 update_rate_hz: float = 10.0):
        self.state = state
        self.on_key = on_key
        self.period_s = 1.0 / update_rate_hz
        self.stopping = threading.Event()
        self.pages = {path: (page_file(name), kind) for path, (name, kind) in PAGES.items()}
        server_class = _Server6 if ":" in host else _Server
        self.httpd = server_class((host, port), _Handler)  # OSError when the address is taken or unknown
        self.httpd.console = self
        self.host = host
        self.port = self.httpd.server_address[1]
        netloc = f"[{host}]:{self.port}" if ":" in host else f"{host}:{self.port}"
        self.url = f"http://{netloc}/"
        self.allowed_hosts = ({f"{name}:{self.port}" for name in ("127.0.0.1", "localhost")} | {f"[::1]:{self.port}"}
                              if host in LOOPBACK else None)
        self._thread = threading.Thread(target=self.httpd.serve_forever, kwargs={"poll_interval": 0.2},
                                        name="sail_web_console", daemon=True)

    def start(self) -> ConsoleServer:
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop serving and end every page's stream; idempotent."""
        if self.stopping.is_set():
            return
        self.stopping.set()
        if self._thread.is_alive():
            self.httpd.shutdown()
            self._thread.join()
        self.httpd.server_close()


class _Handler(BaseHTTPRequestHandler):
    server: _Server
    server_version = "sail_web_console"
    protocol_version = "HTTP/1.1"  # keep-alive: a held key's repeats reuse one connection
    timeout = 10.0  # seconds a socket may stall (a page gone without closing, a slow request)

    def log_message(self, format, *args):  # noqa: A002 - the base class's signature; requests are not logged
        pass

    @property
    def console(self) -> ConsoleServer:
        return self.server.console

    def _host_allowed(self) -> bool:
        allowed = self.console.allowed_hosts
        return allowed is None or self.headers.get("Host", "") in allowed

    def _reply(self, status: int, body: bytes = b"", kind: str = "text/plain; charset=utf-8") -> None:
        self.send_response(status)
        self.send_header("Content-Type", kind)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        self.send_header("Content-Security-Policy", CSP)
        self.end_headers()
        self.wfile.write(body)

    def _json(self, value, status: int = HTTPStatus.OK) -> None:
        self._reply(status, json.dumps(value).encode(), "application/json")

    def do_GET(self):  # noqa: N802 - BaseHTTPRequestHandler's name
        if not self._host_allowed():
            return self._reply(HTTPStatus.FORBIDDEN, b"unknown Host")
        path = self.path.split("?", 1)[0]
        if path in self.console.pages:
            body, kind = self.console.pages[path]
            return self._reply(HTTPStatus.OK, body, kind)
        if path == "/state":
            return self._json(self.console.state.snapshot())
        if path == "/events":
            return self._stream()
        return self._reply(HTTPStatus.NOT_FOUND, b"not found")

    def do_POST(self):  # noqa: N802 - BaseHTTPRequestHandler's name
        if not self._host_allowed():
            return self._reply(HTTPStatus.FORBIDDEN, b"unknown Host")
        if self.path != "/key":
            return self._reply(HTTPStatus.NOT_FOUND, b"not found")
        origin = self.headers.get("Origin")
        if origin is not None and origin != f"http://{self.headers.get('Host', '')}":
            return self._reply(HTTPStatus.FORBIDDEN, b"keys come from this server's own page only")
        if not self.headers.get("Content-Type", "").startswith("application/json"):
            return self._reply(HTTPStatus.UNSUPPORTED_MEDIA_TYPE, b"expected application/json")
        try:
            length = int(self.headers.get("Content-Length", "0"))
            if not 0 < length <= MAX_BODY:
                raise ValueError(f"a body of 1 to {MAX_BODY} bytes, got {length}")
            key = json.loads(self.rfile.read(length))["key"]
            if not isinstance(key, str):
                raise ValueError("key must be a string")
        except (ValueError, KeyError, TypeError) as exc:
            return self._reply(HTTPStatus.BAD_REQUEST, f"expected {{\"key\": \"ArrowLeft\"}}: {exc}".encode())
        name = key_name(key)
        if name is not None:
            self.console.on_key(name)
        return self._json({"published": name})

    def _stream(self) -> None:
        self.send_response(HTTPStatus.OK)
        self.send_header("Content-Type", "text/event-stream")
        self.send_header("Cache-Control", "no-store")
        self.send_header("Connection", "close")  # no length: the stream ends with its connection
        self.end_headers()
        console = self.console
        cursor = None
        last_write = time.monotonic()
        try:
            while not console.stopping.is_set():
                message, cursor = console.state.update(cursor)
                if message is not None:
                    self.wfile.write(b"data: " + json.dumps(message, separators=(",", ":")).encode() + b"\n\n")
                elif time.monotonic() - last_write >= KEEPALIVE_S:
                    self.wfile.write(b": keep-alive\n\n")
                else:
                    console.stopping.wait(console.period_s)
                    continue
                self.wfile.flush()
                last_write = time.monotonic()
                console.stopping.wait(console.period_s)
        except (BrokenPipeError, ConnectionResetError, TimeoutError):
            pass  # the page closed: only its stream ends
        self.close_connection = True
