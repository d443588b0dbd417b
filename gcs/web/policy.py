"""Who may connect to the 3-D view and who may steer through it: the server's security policy.

* **Bind**: loopback needs nothing; any other address needs ``allow_remote=True``, and then a
  random token (``secrets.token_urlsafe(18)``) guards control.
* **Origin**: a browser handshake whose ``Origin`` is not the page's own host and port is refused
  (a web site the operator visits must not drive the swarm through ``ws://127.0.0.1``); clients
  that send no ``Origin`` (tools, tests) are accepted.
* **Token**: compared in constant time (``hmac.compare_digest``); viewing needs none.
* **Limits**: at most ``MAX_CLIENTS`` pages; at most ``MAX_CONTROL_PER_S`` control messages a
  second per page (a token bucket), more are dropped.

Pure decisions on plain values: the server (``gcs.web.server``) asks, counts and answers.
"""

from __future__ import annotations

import hmac
import ipaddress
import secrets
import time
from collections.abc import Callable
from typing import Any
from urllib.parse import urlsplit

__all__ = ["MAX_CLIENTS", "MAX_CONTROL_PER_S", "AccessPolicy", "RateBucket", "is_loopback"]

MAX_CLIENTS = 16
MAX_CONTROL_PER_S = 240  # per page; a headset sends 72-120 xr messages a second, a gamepad page 60


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


class AccessPolicy:
    """The bind, origin and token rules for one server."""

    def __init__(self, host: str, token: str | None = None, allow_remote: bool = False) -> None:
        self.loopback = is_loopback(host)
        if not self.loopback and not allow_remote:
            raise ValueError(f"binding {host!r} (beyond loopback) needs allow_remote=True (swarmgcs view --allow-remote)")
        self.token = token if token is not None else (None if self.loopback else secrets.token_urlsafe(18))

    @property
    def control_needs_token(self) -> bool:
        return self.token is not None

    @staticmethod
    def origin_ok(origin: str | None, request_host: str) -> bool:
        """A handshake's ``Origin`` header against the host:port the page was asked for."""
        if origin is None:  # not a browser (tests, tools): nothing to protect against here
            return True
        try:
            return urlsplit(origin).netloc == request_host
        except ValueError:
            return False

    def token_ok(self, token: Any) -> bool:
        return isinstance(token, str) and self.token is not None and hmac.compare_digest(token, self.token)

    def authorised(self, token: Any) -> bool:
        """May a connection presenting ``token`` (or nothing) steer? Always on a token-free server."""
        return self.token is None or self.token_ok(token)


class RateBucket:
    """A token bucket: ``rate_per_s`` tokens a second, at most ``rate_per_s`` saved up."""

    def __init__(self, rate_per_s: float = MAX_CONTROL_PER_S, monotonic: Callable[[], float] = time.monotonic) -> None:
        self.rate = float(rate_per_s)
        self._monotonic = monotonic
        self.level = self.rate
        self._t = monotonic()

    def take(self) -> bool:
        now = self._monotonic()
        self.level = min(self.rate, self.level + (now - self._t) * self.rate)
        self._t = now
        if self.level < 1.0:
            return False
        self.level -= 1.0
        return True
