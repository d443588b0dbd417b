"""Who may do what with the 3-D view's server: the security policy, apart from the serving.

- **Binding**: loopback by default; any other address only with ``allow_remote`` (``swarmgcs
  view --allow-remote``), and then control needs a token.
- **Token**: none on loopback, a random one (``secrets.token_urlsafe``, 18 bytes) beyond it
  unless one is given; compared in constant time (``hmac.compare_digest``). Without it a page
  sees the frames but its control messages are refused and counted.
- **Origin**: a page on a foreign Origin is refused at the WebSocket handshake, so a web site
  the operator visits cannot drive the swarm through ``ws://127.0.0.1``; a client with no Origin
  header is not a browser (tests, tools) and has nothing to protect against here.
- **Headers**: every HTTP answer says ``no-store``, ``nosniff`` and a Content-Security-Policy
  that allows the page's own scripts and sockets only.
- **Files**: an asset is a file directly in the bundle's folder, never a dotfile, never a path
  that resolves elsewhere.
- **Limits**: at most ``MAX_CLIENTS`` pages; at most ``MAX_CONTROL_PER_S`` control messages (xr,
  gamepad) a second per page (a token bucket; more are dropped and counted).
"""

from __future__ import annotations

import hmac
import ipaddress
import secrets
import time
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

__all__ = ["MAX_CLIENTS", "MAX_CONTROL_PER_S", "MAX_XR_PER_S", "AccessPolicy", "RateBucket", "asset_path", "is_loopback",
           "response_headers"]

MAX_CLIENTS = 16
MAX_CONTROL_PER_S = 240  # per page; more are dropped and counted (a headset sends 72-120 xr, a gamepad page 60)
MAX_XR_PER_S = MAX_CONTROL_PER_S  # the name before the gamepad shared the bucket
_CSP = ("default-src 'self'; connect-src 'self' ws: wss:; style-src 'self' 'unsafe-inline'; "
        "img-src 'self' data:")


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


class AccessPolicy:
    """The binding rule, the token and the origin check for one server."""

    def __init__(self, host: str, token: str | None = None, allow_remote: bool = False) -> None:
        if not is_loopback(host) and not allow_remote:
            raise ValueError(f"binding {host!r} (beyond loopback) needs allow_remote=True (swarmgcs view --allow-remote)")
        self.loopback = is_loopback(host)
        self.token = token if token is not None else (None if self.loopback else secrets.token_urlsafe(18))

    @property
    def control_needs_token(self) -> bool:
        return self.token is not None

    def token_ok(self, token: Any) -> bool:
        return isinstance(token, str) and self.token is not None and hmac.compare_digest(token, self.token)

    def authorised(self, token: Any) -> bool:
        """May a page that shows ``token`` send control messages?"""
        return self.token is None or self.token_ok(token)

    @staticmethod
    def origin_ok(origin: str | None, host: str) -> bool:
        """A handshake's Origin header against the Host it was sent to."""
        if origin is None:  # not a browser (tests, tools): nothing to protect against here
            return True
        try:
            netloc = urlsplit(origin).netloc
        except ValueError:
            return False
        return netloc == host


def response_headers() -> dict[str, str]:
    return {"Cache-Control": "no-store", "X-Content-Type-Options": "nosniff", "Content-Security-Policy": _CSP}


def asset_path(dist_dir: Path, name: str) -> Path | None:
    """The file ``name`` of the bundle in ``dist_dir``, or None when it may not be served."""
    path = (dist_dir / name).resolve()
    if path.parent != dist_dir.resolve() or not path.is_file() or name.startswith("."):
        return None
    return path


class RateBucket:
    """A token bucket of ``per_s`` tokens a second, ``per_s`` deep."""

    def __init__(self, per_s: float = MAX_CONTROL_PER_S) -> None:
        self.per_s = float(per_s)
        self.level = self.per_s
        self.t = time.monotonic()

    def take(self) -> bool:
        now = time.monotonic()
        self.level = min(self.per_s, self.level + (now - self.t) * self.per_s)
        self.t = now
        if self.level < 1.0:
            return False
        self.level -= 1.0
        return True
