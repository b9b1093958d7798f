"""The remote bridge refuses strangers: wrong or missing token, foreign Origin, the web UI, open addresses."""

import base64
import http.client
import os
import socket
import threading

import can
import pytest

pytest.importorskip("can_remote", reason="python-can-remote is not installed")

from hal.bridge import make_server, open_remote_bus, read_token  # noqa: E402
from hal.errors import HalBusError, HalConfigError  # noqa: E402

TOKEN = "0123456789abcdef-bridge-test"


@pytest.fixture
def bridge():
    server = make_server("127.0.0.1", 0, token=TOKEN, interface="virtual", channel="bridge-test")
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield server
    server.shutdown()
    server.server_close()
    thread.join(5)


def _url(server):
    return f"ws://127.0.0.1:{server.server_port}/"


def _handshake(server, headers):
    conn = http.client.HTTPConnection("127.0.0.1", server.server_port, timeout=5)
    key = base64.b64encode(os.urandom(16)).decode()
    conn.request("GET", "/", headers={"Upgrade": "websocket", "Connection": "Upgrade", "Sec-WebSocket-Key": key,
                                      "Sec-WebSocket-Version": "13", **headers})
    status = conn.getresponse().status
    conn.close()
    return status


def test_a_client_with_the_token_exchanges_frames(bridge):
    with open_remote_bus(_url(bridge), token=TOKEN) as a, open_remote_bus(_url(bridge), token=TOKEN) as b:
        a.send(can.Message(arbitration_id=0x201, data=b"\x01\x02", is_extended_id=False))
        msg = b.recv(5)
    assert msg is not None and msg.arbitration_id == 0x201 and bytes(msg.data) == b"\x01\x02"


@pytest.mark.parametrize("token", [None, "wrong-token-wrong-token"])
def test_no_or_wrong_token_is_refused(bridge, token):
    with pytest.raises(HalBusError, match="cannot connect to the bridge"):
        open_remote_bus(_url(bridge), token=token)
    assert bridge.refused == 1


def test_foreign_origin_is_refused_even_with_the_token(bridge):
    auth = {"Authorization": f"Bearer {TOKEN}"}
    assert _handshake(bridge, {**auth, "Origin": "http://evil.example"}) == 403
    assert _handshake(bridge, {**auth, "Origin": "null"}) == 403
    assert bridge.refused == 2


def test_web_ui_is_off(bridge):
    conn = http.client.HTTPConnection("127.0.0.1", bridge.server_port, timeout=5)
    conn.request("GET", "/")
    assert conn.getresponse().status == 404
    conn.close()


def test_an_open_address_needs_tls_and_authentication():
    with pytest.raises(HalConfigError, match="without TLS and authentication"):
        make_server("0.0.0.0", 0, token=TOKEN, interface="virtual", channel="x")
    with pytest.raises(HalConfigError, match="without TLS"):
        make_server(socket.gethostname(), 0, interface="virtual", channel="x")


def test_a_short_token_is_refused():
    with pytest.raises(HalConfigError, match="16"):
        read_token("short")
