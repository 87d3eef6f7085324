"""Where numba caches the compiled model, decided before numba is imported (issue 12 item 3).

numba looks for a writable cache folder in this order: ``NUMBA_CACHE_DIR``, the package's own
``__pycache__`` (in-tree), the per-user cache (``$XDG_CACHE_HOME/numba``, else ``~/.cache/numba``).
When none is writable — a read-only install with no writable home, e.g. a locked-down container
— every ``@njit(cache=True)`` raises ``RuntimeError: cannot cache function …: no locator
available`` at import. `configure` checks the same chain first and, when every folder is
unwritable, points ``NUMBA_CACHE_DIR`` at a per-user folder in the temporary directory
(``$TMPDIR/ppclmp-numba-<uid>``, else ``/tmp/…``); when that is not writable either, caching is
switched off (the model still runs; it compiles on each start). ``PPCLMP_NUMBA_CACHE=off`` switches
it off on purpose. The choice is in `STATE` (``"numba"`` / ``"tmp"`` / ``"off"``, and the folder).
"""
from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

STATE: dict[str, str | None] = {"mode": None, "dir": None}


def _writable(folder: str | os.PathLike) -> bool:
    """As numba tests a cache folder: create it, then a temporary file in it."""
    try:
        os.makedirs(folder, exist_ok=True)
        tempfile.TemporaryFile(dir=folder).close()
        return True
    except OSError:
        return False


def _user_wide(env) -> Path:
    """numba's per-user cache folder (appdirs: $XDG_CACHE_HOME/numba, else $HOME/.cache/numba)."""
    base = env.get("XDG_CACHE_HOME") or os.path.join(env.get("HOME") or os.path.expanduser("~"), ".cache")
    return Path(base) / "numba"


def plan(env: dict | None = None, package_dir: str | os.PathLike | None = None) -> tuple[str, str | None]:
    """(mode, folder) for this environment: ``("numba", None)`` when numba's own chain finds a
    writable folder, ``("tmp", folder)``, or ``("off", None)``."""
    env = os.environ if env is None else env
    if env.get("PPCLMP_NUMBA_CACHE", "").lower() in ("off", "0", "no", "false"):
        return "off", None
    package_dir = Path(package_dir or Path(__file__).resolve().parent)
    locators = [c.strip() for c in env.get("NUMBA_CACHE_LOCATOR_CLASSES", "").split(",") if c.strip()]
    chain = []  # numba's default order; NUMBA_CACHE_LOCATOR_CLASSES narrows it
    if env.get("NUMBA_CACHE_DIR") and (not locators or "UserProvidedCacheLocator" in locators):
        chain.append(env["NUMBA_CACHE_DIR"])
    if not locators or "InTreeCacheLocator" in locators:
        chain.append(package_dir / "__pycache__")
    if not locators or "UserWideCacheLocator" in locators:
        chain.append(_user_wide(env))
    if any(_writable(p) for p in chain):
        return "numba", None
    uid = os.getuid() if hasattr(os, "getuid") else "user"
    tmp = Path(env.get("TMPDIR") or "/tmp") / f"ppclmp-numba-{uid}"
    if _writable(tmp):
        return "tmp", str(tmp)
    return "off", None


def configure() -> None:
    """Apply `plan` once per process (before the model's numba kernels are defined)."""
    if STATE["mode"] is not None:
        return
    mode, folder = plan()
    STATE.update(mode=mode, dir=folder)
    if mode == "tmp":
        os.environ["NUMBA_CACHE_DIR"] = folder
        os.environ.pop("NUMBA_CACHE_LOCATOR_CLASSES", None)
        if "numba" in sys.modules:  # numba read its settings already
            from numba.core import config

            config.CACHE_DIR = folder
            config.CACHE_LOCATOR_CLASSES = ""
    elif mode == "off":
        from numba.core import dispatcher

        def _no_caching(self):  # @njit(cache=True) without a writable folder: compile in memory only
            return None

        dispatcher.Dispatcher.enable_caching = _no_caching
