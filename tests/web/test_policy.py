"""The 3-D view's security policy on its own (gcs/web/policy.py); tests/web/test_server.py checks
it through the server."""

from __future__ import annotations

from pathlib import Path

import pytest

from gcs.web.policy import AccessPolicy, RateBucket, asset_path, is_loopback, response_headers


def test_beyond_loopback_needs_allow_remote_and_then_a_token() -> None:
    assert is_loopback("127.0.0.1") and is_loopback("::1") and is_loopback("localhost")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.168.1.5") and not is_loopback("example.org")
    with pytest.raises(ValueError, match=r"binding '0\.0\.0\.0' \(beyond loopback\) needs allow_remote=True"):
        AccessPolicy("0.0.0.0")
    local = AccessPolicy("127.0.0.1")
    assert local.token is None and local.authorised(None) and local.authorised("anything")
    remote = AccessPolicy("0.0.0.0", allow_remote=True)
    assert isinstance(remote.token, str) and len(remote.token) >= 24
    assert remote.token != AccessPolicy("0.0.0.0", allow_remote=True).token  # random per server
    assert remote.authorised(remote.token) and not remote.authorised(None)
    assert not remote.authorised(remote.token[:-1]) and not remote.authorised(123)
    given = AccessPolicy("127.0.0.1", token="s3cret")
    assert not given.authorised("S3CRET") and given.authorised("s3cret")


@pytest.mark.parametrize("origin, host, ok", [
    (None, "127.0.0.1:8765", True),  # not a browser
    ("http://127.0.0.1:8765", "127.0.0.1:8765", True),
    ("https://evil.example", "127.0.0.1:8765", False),
    ("http://127.0.0.1:9999", "127.0.0.1:8765", False),  # another local site
    ("null", "127.0.0.1:8765", False),
    ("http://[::1", "127.0.0.1:8765", False),  # unparsable
])
def test_a_foreign_origin_is_refused(origin: str | None, host: str, ok: bool) -> None:
    assert AccessPolicy.origin_ok(origin, host) is ok


def test_only_the_bundles_own_files_are_served(tmp_path: Path) -> None:
    dist = tmp_path / "static"
    dist.mkdir()
    (dist / "app.js").write_text("x")
    (dist / ".stamp").write_text("x")
    (tmp_path / "secret.txt").write_text("x")
    assert asset_path(dist, "app.js") == (dist / "app.js").resolve()
    for name in (".stamp", "../secret.txt", "missing.js", "..", "%2e%2e/secret.txt"):
        assert asset_path(dist, name) is None, name
    h = response_headers()
    assert h["Cache-Control"] == "no-store" and h["X-Content-Type-Options"] == "nosniff"
    assert h["Content-Security-Policy"].startswith("default-src 'self'; connect-src 'self' ws: wss:")


def test_the_xr_bucket_allows_its_rate_and_no_more() -> None:
    b = RateBucket(10.0)
    assert sum(b.take() for _ in range(50)) in (10, 11)  # the depth, plus what refilled meanwhile
    b.t -= 0.5  # half a second later: five more
    assert sum(b.take() for _ in range(50)) in (5, 6)
