"""The live Foxglove bridge's server (fleet.runtime.foxglove_ws) speaks Foxglove's WebSocket
protocol to a plain ``websockets`` client that offers only ``foxglove.websocket.v1`` (and to
one offering ``foxglove.sdk.v1``): the channels advertised with their schemas, subscriptions,
message data decoded by Foxglove's own protobuf types, a close frame when it stops; it refuses
another site's page, a DNS-rebound host name and duplicate Host or Origin headers with 403,
like the browser view (which gave 500 for duplicates)."""

from __future__ import annotations

import base64
import http.client
import json
import struct
import time

import pytest
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from websockets.datastructures import Headers
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

from fleet.runtime.foxglove_ws import ChannelSpec, FoxgloveServer
from fleet.runtime.http_guard import refused

KEY = {"Upgrade": "websocket", "Connection": "Upgrade", "Sec-WebSocket-Version": "13",
       "Sec-WebSocket-Key": "dGhlIHNhbXBsZSBub25jZQ=="}


def tf_message(t_ns: int) -> bytes:
    import foxglove.messages as fm

    return fm.FrameTransforms(transforms=[fm.FrameTransform(
        timestamp=fm.Timestamp(t_ns // 10**9, t_ns % 10**9), parent_frame_id="world",
        child_frame_id="r1/base", translation=fm.Vector3(x=1.5, y=-2.0, z=0.0),
        rotation=fm.Quaternion(x=0.0, y=0.0, z=0.0, w=1.0))]).encode()


@pytest.fixture
def server():
    import foxglove.messages as fm

    s = fm.FrameTransforms.get_schema()
    srv = FoxgloveServer("fleet test", [
        ChannelSpec("/tf", "protobuf", s.name, s.encoding, bytes(s.data)),
        ChannelSpec("/plot", "json", "fleet.Plot", "jsonschema", b'{"type": "object"}')],
        origins=("https://app.foxglove.dev", "http://lab.example:3000"))
    yield srv
    srv.stop()


def handshake(ws) -> tuple[dict, dict[str, dict]]:
    info = json.loads(ws.recv(timeout=30))
    adv = json.loads(ws.recv(timeout=30))
    return info, {c["topic"]: c for c in adv["channels"]}


def next_data(ws, srv, topic: str, payload: bytes, log_time: int, timeout: float = 60):
    """Log ``payload`` on ``topic`` until the client gets a message-data frame (the
    subscription reaches the server a moment after it is sent); its fields."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        srv.log(topic, payload, log_time)
        try:
            m = ws.recv(timeout=0.5)
        except TimeoutError:
            continue
        assert isinstance(m, bytes), m
        return m[0], *struct.unpack_from("<IQ", m, 1), m[13:]
    raise AssertionError(f"no message on {topic} within {timeout} s")


def test_a_client_offering_only_foxglove_websocket_v1_gets_channels_and_data(server):
    import foxglove.messages as fm

    url = f"ws://127.0.0.1:{server.port}"
    with connect(url, subprotocols=["foxglove.websocket.v1"], open_timeout=30) as ws:
        assert ws.subprotocol == "foxglove.websocket.v1"
        info, channels = handshake(ws)
        assert info["op"] == "serverInfo" and info["name"] == "fleet test"
        assert info["capabilities"] == []
        tf, plot = channels["/tf"], channels["/plot"]
        assert (tf["encoding"], tf["schemaName"], tf["schemaEncoding"]) == (
            "protobuf", "foxglove.FrameTransforms", "protobuf")
        # the schema is the FileDescriptorSet of Foxglove's own type, base64 as the spec says
        assert base64.b64decode(tf["schema"]) == bytes(fm.FrameTransforms.get_schema().data)
        assert json.loads(plot["schema"]) == {"type": "object"}
        ws.send(json.dumps({"op": "subscribe",
                            "subscriptions": [{"id": 7, "channelId": tf["id"]}]}))
        op, sub, log_time, payload = next_data(ws, server, "/tf", tf_message(2_500_000_000),
                                               2_500_000_000)
        assert (op, sub, log_time) == (1, 7, 2_500_000_000)
        msg = FrameTransforms.FromString(payload)  # Foxglove's published protobuf types
        t = msg.transforms[0]
        assert (t.parent_frame_id, t.child_frame_id) == ("world", "r1/base")
        assert (t.translation.x, t.translation.y, t.rotation.w) == (1.5, -2.0, 1.0)
        assert (t.timestamp.seconds, t.timestamp.nanos) == (2, 500_000_000)
        # a channel not subscribed to sends nothing; after unsubscribe, neither does /tf
        ws.send(json.dumps({"op": "subscribe",
                            "subscriptions": [{"id": 8, "channelId": plot["id"]}]}))
        op, sub, _, payload = next_data(ws, server, "/plot", b'{"x": 1}', 3)
        assert (sub, payload) == (8, b'{"x": 1}')
        ws.send(json.dumps({"op": "unsubscribe", "subscriptionIds": [7, 8]}))
        ws.send(json.dumps({"op": "nonsense"}))  # answered with a warning, not a crash
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            m = ws.recv(timeout=30)
            if isinstance(m, str) and json.loads(m)["op"] == "status":
                break  # the server has handled both messages, in order
        assert "nonsense" in json.loads(m)["message"]
        server.log("/tf", tf_message(1), 1)
        server.log("/plot", b"{}", 1)
        with pytest.raises(TimeoutError):
            ws.recv(timeout=1.0)


def test_the_sdk_subprotocol_is_accepted_and_no_foxglove_one_is_closed_with_a_reason(server):
    url = f"ws://127.0.0.1:{server.port}"
    with connect(url, subprotocols=["foxglove.sdk.v1"], open_timeout=30) as ws:
        assert ws.subprotocol == "foxglove.sdk.v1"
        assert handshake(ws)[0]["op"] == "serverInfo"
    with connect(url, subprotocols=["other.v1", "foxglove.websocket.v1"],
                 open_timeout=30) as ws:
        assert ws.subprotocol == "foxglove.websocket.v1"
    with connect(url, subprotocols=["other.v1"], open_timeout=30) as ws:
        with pytest.raises(ConnectionClosed) as e:
            ws.recv(timeout=30)
    assert e.value.rcvd is not None and e.value.rcvd.code == 1002
    assert "foxglove.websocket.v1" in e.value.rcvd.reason


def test_stopping_the_server_sends_each_client_a_close_frame(server):
    url = f"ws://127.0.0.1:{server.port}"
    with connect(url, subprotocols=["foxglove.websocket.v1"], open_timeout=30) as ws:
        handshake(ws)
        server.stop()
        with pytest.raises(ConnectionClosed) as e:
            ws.recv(timeout=30)
    assert e.value.rcvd is not None, "closed without a close frame"
    assert e.value.rcvd.code == 1001


def status(port: int, headers: list[tuple[str, str]]) -> int:
    """The HTTP status a request to 127.0.0.1:``port`` with exactly ``headers`` gets."""
    c = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
    try:
        c.putrequest("GET", "/", skip_host=True, skip_accept_encoding=True)
        for k, v in headers:
            c.putheader(k, v)
        c.endheaders()
        return c.getresponse().status
    finally:
        c.close()


def test_the_bridge_refuses_other_sites_rebound_hosts_and_duplicate_headers(server):
    port = server.port
    ws = [*KEY.items(), ("Sec-WebSocket-Protocol", "foxglove.websocket.v1")]
    here = ("Host", f"127.0.0.1:{port}")
    assert status(port, [*ws, here]) == 101  # a client that is no web page
    assert status(port, [*ws, ("Host", f"localhost:{port}")]) == 101
    assert status(port, [*ws, here, ("Origin", "https://app.foxglove.dev")]) == 101
    assert status(port, [*ws, here, ("Origin", "http://lab.example:3000")]) == 101  # named
    assert status(port, [*ws, here, ("Origin", f"http://127.0.0.1:{port}")]) == 101
    assert status(port, [*ws, here, ("Origin", "https://evil.example")]) == 403
    assert status(port, [*ws, here, ("Origin", "http://lab.example:3001")]) == 403
    assert status(port, [*ws, ("Host", f"evil.example:{port}")]) == 403  # DNS rebinding
    assert status(port, [*ws, ("Host", f"127.0.0.1:{port + 1}")]) == 403
    assert status(port, [*ws, here, here]) == 403
    assert status(port, [*ws, here, ("Host", f"evil.example:{port}")]) == 403
    assert status(port, [*ws, here, ("Origin", "https://app.foxglove.dev"),
                         ("Origin", "https://evil.example")]) == 403
    assert status(port, [*ws]) == 403  # no Host at all


def test_the_browser_view_refuses_duplicate_host_and_origin_with_403():
    from web.server import start_server, stop_server

    server = start_server(0)
    port = server.get_port()
    here = ("Host", f"127.0.0.1:{port}")
    ws = [*KEY.items(), ("Sec-WebSocket-Protocol", "viser-v1")]
    try:
        assert status(port, [here]) == 200
        assert status(port, [here, here]) == 403
        assert status(port, [here, ("Host", f"evil.example:{port}")]) == 403
        assert status(port, [*ws, here, ("Origin", f"http://127.0.0.1:{port}")]) == 101
        assert status(port, [*ws, here, ("Origin", f"http://127.0.0.1:{port}"),
                             ("Origin", f"http://127.0.0.1:{port}")]) == 403
    finally:
        stop_server(server)


def test_the_check_reads_every_value_of_a_header():
    one = Headers([("Host", "127.0.0.1:8765")])
    assert refused(one, "127.0.0.1", 8765) is None
    assert refused({"Host": "127.0.0.1:8765"}, "127.0.0.1", 8765) is None
    two = Headers([("Host", "127.0.0.1:8765"), ("host", "127.0.0.1:8765")])
    assert refused(two, "127.0.0.1", 8765) == "more than one Host header"
    origins = Headers([("Host", "[::1]:8765"), ("Origin", "http://[::1]:8765"),
                       ("Origin", "http://[::1]:8765")])
    assert refused(origins, "::1", 8765) == "more than one Origin header"
    assert refused(Headers([("Host", "[::1]:8765")]), "::1", 8765) is None
    assert "another site" in refused(Headers([("Host", "localhost:1"), ("Origin", "null")]),
                                     "127.0.0.1", 1)


def test_a_browser_view_in_the_same_process_leaves_the_bridge_its_own_check(server):
    """The browser view's guard wraps websockets' server for viser's: a Foxglove server started
    after a browser view in the same process still lets the Foxglove app's pages in (the
    browser view's check alone would refuse them)."""
    from web.server import start_server, stop_server

    view = start_server(0)
    try:
        import foxglove.messages as fm

        s = fm.FrameTransforms.get_schema()
        srv = FoxgloveServer("fleet test", [
            ChannelSpec("/tf", "protobuf", s.name, s.encoding, bytes(s.data))])
        try:
            head = [*KEY.items(), ("Sec-WebSocket-Protocol", "foxglove.websocket.v1"),
                    ("Host", f"127.0.0.1:{srv.port}")]
            assert status(srv.port, [*head, ("Origin", "https://app.foxglove.dev")]) == 101
            assert status(srv.port, [*head, ("Origin", "https://evil.example")]) == 403
        finally:
            srv.stop()
    finally:
        stop_server(view)
