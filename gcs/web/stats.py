"""The 3-D view server's counters (``WebServerHandle.stats()``; docs/web.md, "Limits and refusals")."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["WebStats"]


@dataclass
class WebStats:
    connections: int = 0  # accepted since start
    clients: int = 0  # open now
    frames_built: int = 0
    frames_sent: int = 0
    malformed: int = 0  # not JSON, not an object, unknown type, bad fields
    oversized: int = 0  # longer than MAX_MESSAGE_BYTES (the page is disconnected)
    refused_control: int = 0  # control without the token (bound beyond loopback)
    refused_origin: int = 0  # handshake from a foreign Origin
    refused_full: int = 0  # handshake beyond MAX_CLIENTS
    xr_accepted: int = 0
    xr_rejected: int = 0  # xr messages that failed validation (also counted in malformed)
    xr_busy: int = 0  # xr from a second page while another owns the input
    xr_rate_limited: int = 0
    xr_unavailable: int = 0  # xr while the loop's operator is not webxr
    pad_accepted: int = 0
    pad_rejected: int = 0  # gamepad messages that failed validation (also counted in malformed)
    pad_busy: int = 0  # gamepad from a second page while another owns the pad input
    pad_rate_limited: int = 0
    pad_unavailable: int = 0  # gamepad while the loop's operator is not the browser gamepad
