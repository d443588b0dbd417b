"""HTTPS/WSS for the 3-D view (gcs/web/tls.py): the kept self-signed certificate, bad
certificate input, and a real Chromium on the HTTPS page under a name that is not localhost
(where only HTTPS makes a secure context, as for a headset on the LAN)."""

from __future__ import annotations

import hashlib
import ssl
import stat
import tempfile
from pathlib import Path

import aiohttp
import pytest
from cryptography import x509
from cryptography.hazmat.primitives.serialization import Encoding

from apps import cli
from gcs.frames import GeoPoint
from gcs.loop import Gcs, GcsConfig, LinkConfig, LoopConfig
from gcs.types import CouzinParams, Tuning
from gcs.web.server import start_web
from gcs.web.tls import TlsError, ensure_self_signed, resolve_tls, server_context, spki_sha256_b64
from px4_contract import DEFAULT_HOME
from web_helpers import ENV, next_of

NAME = "swarmgcs.test"  # resolved to 127.0.0.1 by Chromium's resolver rules; not a "potentially trustworthy" name


def test_self_signed_certificate_is_made_once_and_kept(tmp_path: Path) -> None:
    first = ensure_self_signed(tmp_path)
    again = ensure_self_signed(tmp_path)
    assert first.created and not again.created
    assert again.fingerprint == first.fingerprint  # the headset trusts it once
    der = x509.load_pem_x509_certificate(first.cert.read_bytes()).public_bytes(Encoding.DER)
    assert first.fingerprint == ":".join(f"{b:02X}" for b in hashlib.sha256(der).digest())
    assert stat.S_IMODE(first.key.stat().st_mode) == 0o600
    sans = x509.load_pem_x509_certificate(first.cert.read_bytes()).extensions.get_extension_for_class(
        x509.SubjectAlternativeName).value
    assert "localhost" in sans.get_values_for_type(x509.DNSName)
    assert isinstance(server_context(first), ssl.SSLContext)


def test_bad_certificate_input_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(TlsError, match="go together"):
        resolve_tls(False, tmp_path / "c.pem", None)
    junk = tmp_path / "junk.pem"
    junk.write_text("not a certificate\n")
    with pytest.raises(TlsError, match="not a PEM certificate"):
        resolve_tls(False, junk, junk)
    assert cli.main(["view", "--embedded", "2", "--cert", str(junk), "--key", str(junk)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("swarmgcs view: ") and "junk.pem" in err[0]


async def test_https_page_is_a_secure_context_and_wss_streams(port_offset: int, chromium_path: str,
                                                             tmp_path: Path) -> None:
    """A Gcs of its own with no vehicles (frames flow on the server's timer all the same), one
    server over HTTPS and one over plain HTTP for contrast."""
    playwright_api = pytest.importorskip("playwright.async_api")
    files = ensure_self_signed(tmp_path / "tls")
    config = GcsConfig(link=LinkConfig(host="127.0.0.1", port_offset=port_offset), loop=LoopConfig(seed=0),
                       reference=GeoPoint(DEFAULT_HOME.lat_deg, DEFAULT_HOME.lon_deg, DEFAULT_HOME.alt_amsl_m))
    gcs = Gcs.open(config, params=CouzinParams(), environment=ENV, tuning=Tuning(1.0, 1.0, 0.5), source=None)
    await gcs.start()
    secure = await start_web(gcs, "127.0.0.1", 0, environment=ENV, ssl_context=server_context(files))
    plain = await start_web(gcs, "127.0.0.1", 0, environment=ENV)
    try:
        assert secure.url.startswith("https://") and plain.url.startswith("http://")
        # a client that trusts exactly this certificate's fingerprint gets frames over WSS
        pin = aiohttp.Fingerprint(hashlib.sha256(x509.load_pem_x509_certificate(files.cert.read_bytes())
                                                 .public_bytes(Encoding.DER)).digest())
        async with aiohttp.ClientSession() as http, http.ws_connect(f"wss://127.0.0.1:{secure.port}/ws", ssl=pin) as ws:
            frame = await next_of(ws, "frame", timeout_s=10.0)
            assert frame["seq"] >= 1
        # Chromium, trusting this certificate's public key only (as the headset does once told to)
        flags = ["--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--use-angle=swiftshader",
                 "--enable-unsafe-swiftshader", f"--host-resolver-rules=MAP {NAME} 127.0.0.1",
                 f"--ignore-certificate-errors-spki-list={spki_sha256_b64(files.cert)}"]
        async with playwright_api.async_playwright() as pw:
            ctx = await pw.chromium.launch_persistent_context(tempfile.mkdtemp(prefix="swarmgcs-chromium-"),
                                                              executable_path=chromium_path, headless=True,
                                                              args=flags, bypass_csp=True)
            try:
                page = ctx.pages[0] if ctx.pages else await ctx.new_page()
                await page.goto(f"http://{NAME}:{plain.port}/", timeout=20_000)  # the same page over HTTP
                assert await page.evaluate("window.isSecureContext") is False
                await page.goto(f"https://{NAME}:{secure.port}/", timeout=20_000)
                assert await page.evaluate("window.isSecureContext") is True
                assert await page.evaluate("location.protocol") == "https:"
                await page.wait_for_function("window.swarmgcs && swarmgcs.connected && swarmgcs.frames > 0",
                                             timeout=60_000)  # the page's own WebSocket is wss:
            finally:
                await ctx.close()
    finally:
        await secure.close()
        await plain.close()
        await gcs.close()
