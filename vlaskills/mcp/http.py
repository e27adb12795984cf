"""Streamable HTTP transport: the SDK's ASGI app behind a bearer-token check, on uvicorn.

Binding: 127.0.0.1 by default. A token is *required* whenever the host is
not a loopback address (the server refuses to start without one) and
optional on loopback. Requests without ``Authorization: Bearer <token>`` get
401 before they reach MCP. On loopback the SDK's DNS-rebinding protection
(Host/Origin checks) is on as well.
"""

from __future__ import annotations

import hmac
import ipaddress
import json
import logging
import socket
import sys
from typing import Any

from mcp.server.lowlevel.server import Server
from mcp.server.transport_security import TransportSecuritySettings

__all__ = ["BearerToken", "is_loopback", "serve_http"]

log = logging.getLogger(__name__)

ASGIApp = Any  # (scope, receive, send) -> awaitable
UNAUTHORIZED = -32001  # JSON-RPC server-defined error code for a refused token


def is_loopback(host: str) -> bool:
    """127.0.0.0/8, ::1 and "localhost" are loopback; anything else reaches the network."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:  # a host name: assume it resolves beyond the machine
        return False


class BearerToken:
    """ASGI middleware: HTTP requests must carry ``Authorization: Bearer <token>``."""

    def __init__(self, app: ASGIApp, token: str) -> None:
        if not token:
            raise ValueError("token: expected a non-empty string")
        self.app = app
        self._expected = f"Bearer {token}".encode()

    async def __call__(self, scope: dict[str, Any], receive: Any, send: Any) -> None:
        if scope["type"] == "http":
            given = dict(scope.get("headers") or []).get(b"authorization", b"")
            if not hmac.compare_digest(given, self._expected):
                await self._refuse(send, "missing bearer token" if not given else "invalid token")
                return
        await self.app(scope, receive, send)

    @staticmethod
    async def _refuse(send: Any, reason: str) -> None:
        # a JSON-RPC error body, so MCP clients show the reason rather than a bare 401
        error = {"code": UNAUTHORIZED, "message": f"unauthorized: {reason}"}
        body = json.dumps({"jsonrpc": "2.0", "id": None, "error": error}).encode()
        await send(
            {
                "type": "http.response.start",
                "status": 401,
                "headers": [
                    (b"content-type", b"application/json"),
                    (b"www-authenticate", b'Bearer error="invalid_token"'),
                    (b"content-length", str(len(body)).encode()),
                ],
            }
        )
        await send({"type": "http.response.body", "body": body})


def http_app(server: Server[Any], host: str, token: str | None) -> ASGIApp:
    """The ASGI app: MCP at ``/mcp``, behind the token when one is given."""
    if not is_loopback(host) and not token:
        raise ValueError(f"listening on {host} (beyond loopback) requires a token")
    security = (
        None
        if is_loopback(host)
        else TransportSecuritySettings(
            enable_dns_rebinding_protection=False  # remote clients use any Host; the token guards
        )
    )
    app = server.streamable_http_app(host=host, transport_security=security)
    return BearerToken(app, token) if token else app


def serve_http(
    server: Server[Any], host: str = "127.0.0.1", port: int = 8765, token: str | None = None
) -> None:
    """Serve until interrupted; prints ``listening on URL`` to stderr once bound (port 0: any)."""
    import uvicorn

    app = http_app(server, host, token)
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    sock.bind((host, port))
    sock.listen(128)  # connections queue until uvicorn accepts them: no start-up race
    bound = sock.getsockname()[1]
    shown = f"[{host}]" if family == socket.AF_INET6 else host
    config = uvicorn.Config(app, log_level="warning", lifespan="on", timeout_graceful_shutdown=2)
    print(
        f"vlaskills MCP server listening on http://{shown}:{bound}/mcp"
        + ("" if token else " (no token)"),
        file=sys.stderr,
        flush=True,
    )
    uvicorn.Server(config).run(sockets=[sock])
