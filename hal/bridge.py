"""The CAN-over-WebSocket bridge for two processes, closed to strangers.

``python -m hal.bridge`` serves one python-can bus over WebSocket (python-can-remote's
protocol) for ``interface = "remote"`` buses, with these rules:

* It listens on 127.0.0.1 unless ``--host`` names another address; then it needs TLS
  (``--cert``/``--key``) and an authentication token (``--token-file`` or the
  ``HAL_BRIDGE_TOKEN`` variable) or client certificates (``--client-ca``), and refuses
  to start without them.
* A client must present the token (``Authorization: Bearer <token>``) when one is set;
  the comparison takes constant time.
* A handshake that carries an ``Origin`` header (every browser sends one) is refused
  unless the origin is listed with ``--allow-origin``: a web page open on the lab PC
  cannot reach the bus, not even on localhost.
* The web UI (a page that can send frames) is off unless ``--web-ui`` is given.
* A client cannot choose the server's interface, channel or any other bus option.

The client side is :func:`open_remote_bus` (used by :func:`hal.bus.open_bus` for
``interface = "remote"``, with the bus keys ``token``, ``token_file`` and ``ca_file``).
Needs python-can-remote; imported only when used.
"""

from __future__ import annotations

import argparse
import hmac
import ipaddress
import logging
import os
import ssl
import sys
from pathlib import Path
from typing import Any, Sequence

from .errors import HalBusError, HalConfigError

__all__ = ["DEFAULT_HOST", "DEFAULT_PORT", "TOKEN_ENV", "make_server", "open_remote_bus", "read_token", "main"]

#: Address the bridge listens on by default: this machine only.
DEFAULT_HOST = "127.0.0.1"
#: TCP port of the bridge (python-can-remote's default).
DEFAULT_PORT = 54701
#: Environment variable holding the bridge's authentication token.
TOKEN_ENV = "HAL_BRIDGE_TOKEN"

_CLIENT_KEYS = ("receive_own_messages",)
log = logging.getLogger(__name__)


def _remote() -> Any:
    try:
        import can_remote  # type: ignore[import-not-found]  # noqa: PLC0415 - optional, lazy
    except ImportError:
        raise HalConfigError("the remote bridge needs the python-can-remote package, which is not installed",
                             key="bus.interface", allowed="pip install python-can-remote") from None
    return can_remote


def read_token(token: str | None = None, token_file: str | os.PathLike[str] | None = None) -> str | None:
    """The token given, read from ``token_file``, or from ``$HAL_BRIDGE_TOKEN``; None if none is set."""
    if token_file is not None:
        try:
            token = Path(token_file).read_text(encoding="utf-8").strip()
        except (OSError, UnicodeDecodeError) as exc:
            raise HalConfigError(f"cannot read token file {token_file}: {exc}", key="bus.token_file",
                                 allowed="a readable text file holding the token") from None
    if token is None:
        token = os.environ.get(TOKEN_ENV) or None
    if token is not None and (not isinstance(token, str) or len(token) < 16):
        raise HalConfigError("the bridge token is shorter than 16 characters", key="bus.token",
                             allowed="a random string of 16 or more characters (e.g. `openssl rand -hex 16`)")
    return token


def _is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def make_server(host: str = DEFAULT_HOST, port: int = DEFAULT_PORT, *, token: str | None = None,
                cert: str | None = None, key: str | None = None, client_ca: str | None = None,
                allow_origins: Sequence[str] = (), web_ui: bool = False, **bus_config: Any) -> Any:
    """A bridge server (``serve_forever()`` / ``shutdown()`` / ``server_close()``) with the rules above.

    Raises
    ------
    HalConfigError
        Another address than loopback without TLS and a token or client certificates.
    """
    can_remote = _remote()
    from can_remote.server import ClientRequestHandler, RemoteServer, RemoteServerProtocol  # noqa: PLC0415
    from can_remote.websocket import WebSocket, get_accept_key  # noqa: PLC0415

    if not _is_loopback(host) and not (cert and (token or client_ca)):
        raise HalConfigError(f"the bridge would listen on {host}, reachable from the network, without TLS and "
                             f"authentication", key="--host",
                             allowed="127.0.0.1 (default), or --cert/--key with --token-file or --client-ca")
    context = None
    if cert:
        context = ssl.create_default_context(ssl.Purpose.CLIENT_AUTH)
        context.load_cert_chain(certfile=cert, keyfile=key)
        if client_ca:
            context.load_verify_locations(cafile=client_ca)
            context.verify_mode = ssl.CERT_REQUIRED
    origins = frozenset(allow_origins)
    expected = None if token is None else f"Bearer {token}".encode()

    class Protocol(RemoteServerProtocol):
        _filtered = False

        def recv(self, timeout: float | None = None) -> Any:
            event = super().recv(timeout)
            if not self._filtered and isinstance(event, dict) and event.get("type") == "bus_request":
                self._filtered = True  # a client cannot choose the server's bus
                asked = (event.get("payload") or {}).get("config") or {}
                event["payload"] = {"config": {k: v for k, v in asked.items() if k in _CLIENT_KEYS}}
            return event

    class Handler(ClientRequestHandler):
        def _refuse(self, code: int, why: str) -> None:
            self.server.refused += 1
            log.warning("bridge: refused %s: %s", self.address_string(), why)
            self.send_error(code, why)

        def do_GET(self) -> None:
            if self.headers.get("Upgrade", "").lower() != "websocket":
                if web_ui and not self.headers.get("Origin"):
                    self.send_trace_webpage()
                else:
                    self._refuse(404, "no web UI (start the bridge with --web-ui)")
                return
            origin = self.headers.get("Origin")
            if origin is not None and origin not in origins:
                self._refuse(403, f"origin {origin!r} is not allowed")
                return
            if expected is not None:
                given = (self.headers.get("Authorization") or "").encode()
                if not hmac.compare_digest(given, expected):
                    self._refuse(401, "missing or wrong token")
                    return
            self.send_response(101)
            self.send_header("Upgrade", "WebSocket")
            self.send_header("Connection", "Upgrade")
            self.send_header("Sec-WebSocket-Accept", get_accept_key(self.headers["Sec-WebSocket-Key"]))
            asked = [p.strip() for p in self.headers.get("Sec-WebSocket-Protocol", "can.json.v1").split(",")]
            protocol = "can.binary+json.v1" if "can.binary+json.v1" in asked else "can.json.v1"
            self.send_header("Sec-WebSocket-Protocol", protocol)
            self.end_headers()
            websocket = WebSocket(None, protocol, sock=self.request)
            proto = Protocol(self.server.config, websocket)
            self.server.clients.append(proto)
            try:
                proto.run()
            finally:
                self.server.clients.remove(proto)

    class Server(RemoteServer):
        refused = 0

        def __init__(self) -> None:
            self.config = bus_config
            self.clients = []
            RemoteServer.__bases__[1].__init__(self, (host, port), Handler)  # HTTPServer
            if context is not None:
                self.socket = context.wrap_socket(self.socket, server_side=True)

    del can_remote
    return Server()


def open_remote_bus(channel: str, *, token: str | None = None, ca_file: str | None = None,
                    **config: Any) -> Any:
    """A python-can bus connected to a bridge at ``channel`` (``ws://`` or ``wss://host:port/``).

    ``wss://`` verifies the server's certificate against ``ca_file`` (or the system's
    authorities); the token is sent as ``Authorization: Bearer``.
    """
    _remote()
    from can_remote.client import RemoteBus, RemoteClientProtocol  # noqa: PLC0415
    from can_remote.websocket import WebSocket  # noqa: PLC0415

    url = channel if "://" in channel else "ws://" + channel
    context = ssl.create_default_context(cafile=ca_file) if url.startswith("wss://") else None

    class Bus(RemoteBus):
        def __init__(self) -> None:
            headers = {"Authorization": f"Bearer {token}"} if token else {}
            websocket = WebSocket(url, ["can.binary+json.v1", "can.json.v1"], headers=headers,
                                  ssl_context=context)
            self.remote_protocol = RemoteClientProtocol(config, websocket)
            self.socket = websocket.socket
            self.channel_info = self.remote_protocol.channel_info
            self.channel = channel
            RemoteBus.__bases__[0].__init__(self, channel)

    try:
        return Bus()
    except HalConfigError:
        raise
    except (AssertionError, OSError, ssl.SSLError, Exception) as exc:
        raise HalBusError(f"cannot connect to the bridge at {url}: "
                          f"{exc or type(exc).__name__} (is it running, and is the token right?)") from None


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m hal.bridge``: serve one bus (exit 2 on a bad option, 0 on Ctrl-C)."""
    p = argparse.ArgumentParser(prog="python -m hal.bridge", description=__doc__.split("\n\n")[0])
    p.add_argument("--interface", default="virtual", help="python-can interface served (default virtual)")
    p.add_argument("--channel", default="0", help="its channel (default 0)")
    p.add_argument("--host", default=DEFAULT_HOST, help="address to listen on (default 127.0.0.1)")
    p.add_argument("--port", type=int, default=DEFAULT_PORT, help=f"TCP port (default {DEFAULT_PORT})")
    p.add_argument("--token-file", help=f"file holding the token clients must send (or ${TOKEN_ENV})")
    p.add_argument("--cert", help="TLS certificate (PEM); needed for another address than loopback")
    p.add_argument("--key", help="TLS private key (PEM)")
    p.add_argument("--client-ca", help="require client certificates signed by this CA (PEM)")
    p.add_argument("--allow-origin", action="append", default=[], help="browser origin allowed (repeatable)")
    p.add_argument("--web-ui", action="store_true", help="serve the web UI, which can send frames")
    args = p.parse_args(argv)
    try:
        token = read_token(token_file=args.token_file)
        server = make_server(args.host, args.port, token=token, cert=args.cert, key=args.key,
                             client_ca=args.client_ca, allow_origins=args.allow_origin, web_ui=args.web_ui,
                             interface=args.interface, channel=args.channel)
    except HalConfigError as exc:
        print(f"hal.bridge: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"hal.bridge: error: cannot listen on {args.host}:{args.port}: {exc.strerror}", file=sys.stderr)
        return 2
    scheme = "wss" if args.cert else "ws"
    print(f"hal.bridge: serving {args.interface} {args.channel} on {scheme}://{args.host}:{server.server_port}/"
          f" (token {'required' if token else 'not set'})", file=sys.stderr, flush=True)
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        server.server_close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
