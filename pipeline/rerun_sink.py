"""Where a Rerun stream goes: an .rrd file, a viewer started here, a running viewer, or a web
viewer served from here — every server bound to 127.0.0.1 only.

rerun-sdk 0.41 facts this module is written against (checked in the installed package):
* ``rr.serve_grpc`` / ``RecordingStream.serve_grpc`` and ``rr.serve_web_viewer`` take no host and
  listen on 0.0.0.0 (all interfaces); ``rr.GrpcServerSink`` takes ``bind_ip`` (default 0.0.0.0).
* ``rr.spawn`` starts the viewer with ``--port`` only, so its gRPC server also listens on 0.0.0.0.
* The bundled ``rerun`` executable takes ``--bind IP`` for its gRPC server *and* its web-viewer
  server (``--serve-web``), default 0.0.0.0.
So `--rerun-spawn` and `--rerun-serve` start the bundled executable themselves with ``--bind
127.0.0.1`` and stream to it with ``connect_grpc``; nothing here listens on another interface.
"""
from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable

from .errors import UsageError

DEFAULT_GRPC_PORT = 9876
DEFAULT_WEB_PORT = 9090
HOST = "127.0.0.1"
URL_SCHEMES = ("rerun://", "rerun+http://", "rerun+https://")


def viewer_executable() -> str:
    """The ``rerun`` executable shipped with rerun-sdk (``PPCLMP_RERUN_EXECUTABLE`` overrides it)."""
    override = os.environ.get("PPCLMP_RERUN_EXECUTABLE")
    if override:
        return override
    import rerun_cli

    exe = Path(rerun_cli.__file__).resolve().parent / ("rerun.exe" if sys.platform.startswith("win") else "rerun")
    if not exe.is_file():
        raise UsageError(f"the Rerun viewer executable is missing ({exe}); reinstall rerun-sdk")
    return str(exe)


def check_url(url: str) -> str:
    """A viewer URL as `connect_grpc` takes it (``rerun+http://HOST:PORT/proxy``), else one line."""
    if not url.startswith(URL_SCHEMES) or not url.rstrip("/").endswith("/proxy"):
        raise UsageError(f"--rerun-connect {url!r}: expected rerun+http://HOST:PORT/proxy "
                         f"(scheme {', '.join(URL_SCHEMES)}; path /proxy)")
    return url


def url_address(url: str) -> tuple[str, int]:
    """(host, port) of a viewer URL (rerun+http default port 80, rerun:// and rerun+https 443)."""
    from urllib.parse import urlsplit

    u = urlsplit(url.replace("rerun+", "", 1).replace("rerun://", "https://", 1))
    try:
        port = u.port
    except ValueError:
        port = None
    return u.hostname or "", port or (443 if u.scheme == "https" else 80)


def check_listening(url: str) -> None:
    """One line (exit 2) before any work when nothing accepts connections at `url`'s address."""
    host, port = url_address(url)
    try:
        with socket.create_connection((host, port), timeout=3.0):
            pass
    except OSError as exc:
        raise UsageError(f"--rerun-connect {url}: no Rerun viewer listening at {host}:{port} ({exc.strerror or exc}); "
                         f"start one (`rerun`), or use --rerun-spawn / --rerun-serve") from None


def grpc_url(port: int) -> str:
    return f"rerun+http://{HOST}:{port}/proxy"


def web_url(web_port: int, grpc_port: int) -> str:
    return f"http://{HOST}:{web_port}/?url={grpc_url(grpc_port)}"


def port_in_use(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.settimeout(0.2)
        return s.connect_ex((HOST, port)) == 0


def wait_for_port(port: int, proc: subprocess.Popen | None = None, timeout_s: float = 20.0) -> None:
    t_end = time.monotonic() + timeout_s
    while time.monotonic() < t_end:
        if port_in_use(port):
            return
        if proc is not None and proc.poll() is not None:
            raise UsageError(f"the Rerun executable exited (status {proc.returncode}) before listening on {HOST}:{port}"
                             " (no display for a viewer window? use --rerun-serve and a browser)")
        time.sleep(0.05)
    raise UsageError(f"the Rerun executable did not listen on {HOST}:{port} within {timeout_s:.0f} s")


def start_viewer(grpc_port: int, *, web_port: int | None = None, detach: bool = True) -> subprocess.Popen:
    """Start the bundled ``rerun`` bound to 127.0.0.1: a native viewer (``web_port`` None) or a
    web-viewer server (``--serve-web``) with its gRPC proxy; returns once it listens."""
    if port_in_use(grpc_port):
        raise UsageError(f"port {grpc_port} on {HOST} is already in use (a viewer running? use --rerun-connect "
                         f"{grpc_url(grpc_port)}, or choose --rerun-port)")
    if web_port is not None and port_in_use(web_port):
        raise UsageError(f"port {web_port} on {HOST} is already in use: choose --rerun-web-port")
    argv = [viewer_executable(), "--bind", HOST, "--port", str(grpc_port)]
    if web_port is None:
        argv += ["--expect-data-soon"]
    else:
        argv += ["--serve-web", "--web-viewer-port", str(web_port)]
    env = {**os.environ, "RERUN_APP_ONLY": "true"}  # what rr.spawn passes: the viewer as an app
    proc = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=detach, env=env)
    wait_for_port(grpc_port, proc)
    if web_port is not None:
        wait_for_port(web_port, proc)
    return proc


def emit(target, blueprint, log: Callable, *, recording_id: str | None = None, say=None):
    """Log with `log(rec)` to `target`: ("save", path), ("spawn", port), ("connect", url) or
    ("serve", (grpc_port, web_port)). Returns the server process for "serve" (the caller waits),
    else None."""
    from .rerun_view import new_stream

    say = say or (lambda msg: None)
    kind, arg = target
    rec = new_stream(recording_id)
    proc = None
    if kind == "save":
        rec.save(str(arg), default_blueprint=blueprint)
    elif kind == "spawn":
        proc = start_viewer(int(arg))
        rec.connect_grpc(grpc_url(int(arg)), default_blueprint=blueprint)
        say(f"viewer started (pid {proc.pid}) on {grpc_url(int(arg))}")
    elif kind == "connect":
        rec.connect_grpc(check_url(str(arg)), default_blueprint=blueprint)
    elif kind == "serve":
        grpc_port, web_port = arg
        proc = start_viewer(int(grpc_port), web_port=int(web_port), detach=False)
        rec.connect_grpc(grpc_url(int(grpc_port)), default_blueprint=blueprint)
    else:  # pragma: no cover - programming error
        raise ValueError(f"unknown Rerun target {kind!r}")
    try:
        log(rec)
        rec.flush()  # a gRPC sink: blocks until the data are sent
        rec.disconnect()
    except RuntimeError as exc:  # the gRPC client gave up (the viewer went away)
        if proc is not None and kind == "serve":
            proc.terminate()
        raise UsageError(f"Rerun {kind}: {str(exc).splitlines()[0] if str(exc) else exc}") from None
    return proc if kind == "serve" else None


def serve_until_interrupted(proc: subprocess.Popen, grpc_port: int, web_port: int, who: str) -> None:
    """Keep the web viewer up until Ctrl-C / SIGTERM, then stop it."""
    print(f"ppclmp {who}: Rerun web viewer at {web_url(web_port, grpc_port)} (listening on {HOST} only; Ctrl-C to stop)",
          file=sys.stderr, flush=True)
    stop = {"now": False}

    def _stop(signum, frame):
        stop["now"] = True

    old = signal.signal(signal.SIGTERM, _stop)
    try:
        while not stop["now"] and proc.poll() is None:
            time.sleep(0.1)
    except KeyboardInterrupt:
        pass
    finally:
        signal.signal(signal.SIGTERM, old)
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


def add_live_options(p, *, what: str) -> None:
    """--rerun-spawn, --rerun-connect URL, --rerun-serve, --rerun-port, --rerun-web-port."""
    g = p.add_argument_group("live Rerun views (besides --rerun FILE.rrd)")
    g.add_argument("--rerun-spawn", action="store_true", help=f"start a local Rerun viewer (bound to {HOST}) and stream {what} to it")
    g.add_argument("--rerun-connect", metavar="URL", help=f"stream {what} to a running viewer, e.g. {grpc_url(DEFAULT_GRPC_PORT)}")
    g.add_argument("--rerun-serve", action="store_true",
                   help=f"serve a web viewer of {what} on http://{HOST}:PORT (only this machine can connect); waits for Ctrl-C")
    g.add_argument("--rerun-port", type=int, default=DEFAULT_GRPC_PORT, metavar="PORT",
                   help=f"gRPC port of --rerun-spawn / --rerun-serve (default {DEFAULT_GRPC_PORT})")
    g.add_argument("--rerun-web-port", type=int, default=DEFAULT_WEB_PORT, metavar="PORT",
                   help=f"HTTP port of --rerun-serve's web viewer (default {DEFAULT_WEB_PORT})")


def live_targets(args) -> list:
    """The live targets named on the command line, checked before any work (one line, exit 2)."""
    out = []
    for opt in ("rerun_port", "rerun_web_port"):
        v = getattr(args, opt, None)
        if v is not None and not (1 <= v <= 65535):
            raise UsageError(f"--{opt.replace('_', '-')} {v}: expected a port 1..65535")
    if getattr(args, "rerun_spawn", False):
        out.append(("spawn", args.rerun_port))
    if getattr(args, "rerun_connect", None):
        check_listening(check_url(args.rerun_connect))
        out.append(("connect", args.rerun_connect))
    if getattr(args, "rerun_serve", False):
        if args.rerun_spawn and args.rerun_port == DEFAULT_GRPC_PORT:
            raise UsageError("--rerun-spawn and --rerun-serve both start a server on --rerun-port: use one")
        if args.rerun_port == args.rerun_web_port:
            raise UsageError(f"--rerun-port and --rerun-web-port are both {args.rerun_port}: choose two ports")
        out.append(("serve", (args.rerun_port, args.rerun_web_port)))
    return out


def emit_live(targets, blueprint, log: Callable, who: str, *, say=None) -> None:
    """Stream to each live target (after the files are written); --rerun-serve waits for Ctrl-C."""
    for target in targets:
        proc = emit(target, blueprint, log, say=say)
        if target[0] == "serve":
            serve_until_interrupted(proc, *target[1], who)
