"""Headless Chromium for the reports: HTML → PDF (``ppclmp batch --pdf``), and a screenshot or the
DOM after scripts ran (the tests check the rendered report with them).

Chromium is found as ``$PPCLMP_CHROMIUM``, else ``chromium``, ``chromium-browser``,
``google-chrome`` on PATH (Debian: ``apt-get install chromium``). It runs with a fresh empty
profile and without network side traffic (the flags below; without them it can hang on a closed
network), and is killed after `timeout_s`.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from pathlib import Path

FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--disable-extensions", "--disable-dev-shm-usage", "--hide-scrollbars", "--mute-audio")
CANDIDATES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")


class BrowserError(RuntimeError):
    """Chromium is missing, failed or timed out (the message says which, and how to install it)."""


def find_chromium() -> str | None:
    env = os.environ.get("PPCLMP_CHROMIUM")
    if env:
        return env if Path(env).is_file() or shutil.which(env) else None
    for name in CANDIDATES:
        exe = shutil.which(name)
        if exe:
            return exe
    return None


def _run(args: list[str], out: Path | None, timeout_s: float) -> subprocess.CompletedProcess:
    exe = find_chromium()
    if exe is None:
        raise BrowserError("no Chromium found for the PDF (install it: apt-get install chromium, "
                           "or set PPCLMP_CHROMIUM to the browser's path)")
    with tempfile.TemporaryDirectory(prefix="ppclmp-chromium-") as profile:
        cmd = [exe, *FLAGS, f"--user-data-dir={profile}", *args]
        try:
            proc = subprocess.run(cmd, capture_output=True, timeout=timeout_s, stdin=subprocess.DEVNULL)
        except subprocess.TimeoutExpired:
            raise BrowserError(f"chromium did not finish within {timeout_s:g} s") from None
    if proc.returncode != 0 or (out is not None and (not out.exists() or out.stat().st_size == 0)):
        tail = proc.stderr.decode(errors="replace").strip().splitlines()[-1:] or [""]
        raise BrowserError(f"chromium failed (exit {proc.returncode}): {tail[0][:200]}")
    return proc


def html_to_pdf(html_path: str | os.PathLike, pdf_path: str | os.PathLike, timeout_s: float = 120.0) -> None:
    """Print `html_path` to `pdf_path` (A4 from the report's @page rule, no browser header/footer)."""
    pdf = Path(pdf_path)
    _run(["--no-pdf-header-footer", "--run-all-compositor-stages-before-draw", f"--print-to-pdf={pdf}",
          Path(html_path).absolute().as_uri()], pdf, timeout_s)


def screenshot(html_path: str | os.PathLike, png_path: str | os.PathLike, width: int = 1100, height: int = 3000,
               timeout_s: float = 120.0) -> None:
    """A PNG of the page's first `width` × `height` CSS pixels (device scale 1)."""
    png = Path(png_path)
    _run(["--force-device-scale-factor=1", f"--window-size={width},{height}", f"--screenshot={png}",
          "--run-all-compositor-stages-before-draw", Path(html_path).absolute().as_uri()], png, timeout_s)


def dump_dom(html_path: str | os.PathLike, width: int = 1100, height: int = 3000, timeout_s: float = 120.0) -> str:
    """The page's DOM after its scripts ran, at the same window size as `screenshot`."""
    proc = _run(["--force-device-scale-factor=1", f"--window-size={width},{height}", "--virtual-time-budget=5000",
                 "--dump-dom", Path(html_path).absolute().as_uri()], None, timeout_s)
    return proc.stdout.decode(errors="replace")
