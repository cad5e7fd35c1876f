"""The web console's HTTP server without ROS: the page and its script, the stream of updates to several pages,
the keys in, requests from other sites refused, a closed page ending only its own stream."""

from __future__ import annotations

from collections.abc import Iterator
import http.client
import json
import re
import socket

import pytest
from sail_sim.core import WorldConfig, default_course, describe
from sail_teleop.core.console import ConsoleState
from sail_teleop.core.console_server import ConsoleServer

WORLD = describe(WorldConfig(), default_course(), ("teacher", "robot1"))
TIMEOUT_S = 10.0


@pytest.fixture
def served() -> Iterator[tuple[ConsoleServer, list[str]]]:
    state = ConsoleState("teacher")
    state.set_world(WORLD)
    keys: list[str] = []
    server = ConsoleServer(state, keys.append, "127.0.0.1", 0, update_rate_hz=50.0).start()
    try:
        yield server, keys
    finally:
        server.stop()


def request(server: ConsoleServer, method: str, path: str, body: bytes | None = None, headers=None):
    connection = http.client.HTTPConnection("127.0.0.1", server.port, timeout=TIMEOUT_S)
    connection.request(method, path, body=body, headers=headers or {})
    response = connection.getresponse()
    data = response.read()
    connection.close()
    return response, data


def post_key(server: ConsoleServer, key, headers=None):
    body = json.dumps({"key": key}).encode()
    return request(server, "POST", "/key", body, {"Content-Type": "application/json", **(headers or {})})


class Stream:
    """One page's /events stream, read line by line."""

    def __init__(self, server: ConsoleServer):
        self.connection = http.client.HTTPConnection("127.0.0.1", server.port, timeout=TIMEOUT_S)
        self.connection.request("GET", "/events")
        self.response = self.connection.getresponse()
        assert self.response.status == 200
        assert self.response.getheader("Content-Type") == "text/event-stream"

    def next_message(self) -> dict:
        """The next data message (keep-alive comments skipped)."""
        while True:
            line = self.response.fp.readline()
            assert line, "the stream ended"
            if line.startswith(b"data: "):
                return json.loads(line[len(b"data: "):])

    def close(self) -> None:
        self.connection.close()


def test_the_page_and_its_script_are_served_and_fetch_nothing_from_elsewhere(served):
    server, _ = served
    assert server.url == f"http://127.0.0.1:{server.port}/" and server.port > 0
    response, page = request(server, "GET", "/")
    assert response.status == 200 and response.getheader("Content-Type").startswith("text/html")
    assert "default-src 'self'" in response.getheader("Content-Security-Policy")
    response, script = request(server, "GET", "/console.js")
    assert response.status == 200 and response.getheader("Content-Type") == "text/javascript"
    for text in (page.decode(), script.decode()):
        assert not re.search(r"https?://|//[a-z0-9.-]+\.[a-z]{2,}/", text)  # no CDN, no external fetch
    assert b'<script src="/console.js">' in page and b'<canvas id="course"' in page
    assert request(server, "GET", "/nothing")[0].status == 404


def test_state_is_the_whole_snapshot(served):
    server, _ = served
    response, body = request(server, "GET", "/state")
    state = json.loads(body)
    assert response.status == 200 and state["reset"] and state["world"]["boats"] == ["teacher", "robot1"]


def test_several_pages_stream_and_a_closed_one_ends_only_its_own_stream(served):
    server, _ = served
    first, second = Stream(server), Stream(server)
    for stream in (first, second):
        message = stream.next_message()
        assert message["reset"] and message["world"]["targets"][0]["name"] == "east"
    server.state.on_odom("teacher", (1.0, 2.0, 0.5), (2.0, 0.0), 0.0, 7)
    for stream in (first, second):
        message = stream.next_message()
        assert not message["reset"] and message["boats"]["teacher"]["track"] == [[1.0, 2.0]]
    first.close()
    server.state.on_phase("teach")
    assert second.next_message()["phase"] == "teach"
    third = Stream(server)  # a page opened later gets everything
    assert third.next_message()["boats"]["teacher"]["x"] == 1.0
    second.close()
    third.close()


def test_stop_ends_every_stream(served):
    server, _ = served
    stream = Stream(server)
    stream.next_message()
    server.stop()
    while line := stream.response.fp.readline():  # whatever was sent, then the end
        assert line.startswith((b"data: ", b":")) or line == b"\n"
    stream.close()


def test_keys_are_published_by_keyboard_node_name(served):
    server, keys = served
    response, body = post_key(server, "ArrowLeft")
    assert response.status == 200 and json.loads(body) == {"published": "left"}
    assert json.loads(post_key(server, " ")[1]) == {"published": "space"}
    assert json.loads(post_key(server, "Shift")[1]) == {"published": None}  # no name: nothing published
    assert keys == ["left", "space"]
    assert server.state.snapshot()["keys"]["sent"] == 0  # counted by on_key's owner once it has published


@pytest.mark.parametrize(("body", "headers", "status"), [
    (b'{"key": "ArrowLeft"}', {"Content-Type": "text/plain"}, 415),  # a form or no-cors fetch of another site
    (b'{"key": "ArrowLeft"}', {"Content-Type": "application/json", "Origin": "http://example.org"}, 403),
    (b'{"key": "ArrowLeft"}', {"Content-Type": "application/json", "Host": "attacker.example:80"}, 403),
    (b"not json", {"Content-Type": "application/json"}, 400),
    (b'{"key": 5}', {"Content-Type": "application/json"}, 400),
    (b'{"nokey": "x"}', {"Content-Type": "application/json"}, 400),
    (b"x" * 2000, {"Content-Type": "application/json"}, 400),
])
def test_keys_from_elsewhere_or_malformed_are_refused(served, body, headers, status):
    server, keys = served
    assert request(server, "POST", "/key", body, headers)[0].status == status
    assert keys == []


def test_own_origin_and_localhost_are_answered(served):
    server, keys = served
    port = server.port
    assert post_key(server, "ArrowRight", {"Origin": f"http://127.0.0.1:{port}"})[0].status == 200
    assert post_key(server, "ArrowRight", {"Host": f"localhost:{port}", "Origin": f"http://localhost:{port}"}
                    )[0].status == 200
    assert request(server, "GET", "/", headers={"Host": f"rebound.example:{port}"})[0].status == 403
    assert keys == ["right", "right"]


def test_a_taken_port_is_an_error():
    holder = socket.socket()
    holder.bind(("127.0.0.1", 0))
    holder.listen()
    try:
        with pytest.raises(OSError):
            ConsoleServer(ConsoleState(), lambda _key: None, "127.0.0.1", holder.getsockname()[1])
    finally:
        holder.close()
