"""Outputs: checked before any work, written atomically, several moved into place together.

* `check_output` (before computing): the path is not a folder, its folder exists or can be made
  and takes a new file (probed with a real temporary file, so read-only file systems and full
  permissions are both caught), an existing regular file is replaced only when it looks like a
  ppclmp output (else ``--force``), and an input is never overwritten without ``--force``.
  A problem is one `UsageError` line naming the option and the path (exit 2).
* `atomic_path` / `write_text_atomic`: write to a temporary name in the target's folder, then
  rename over the target, so an interrupted run never leaves a half-written file. A target that
  exists and is not a regular file (a FIFO, a device such as /dev/full or /dev/stdout) is written
  through (the finished bytes are copied into it), never replaced.
* `OutputSet`: a command's outputs, declared (and checked) up front, each rendered by a function
  into a temporary file after the work; `commit` then moves them all into place with Ctrl-C held
  and the target folders locked, so an error or Ctrl-C part-way leaves all outputs or none, and
  two concurrent commands cannot interleave their files. ``"-"`` means standard output.
"""
from __future__ import annotations

import contextlib
import fcntl
import os
import re
import shutil
import stat
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable

from .errors import UsageError

STDOUT = "-"
# How a ppclmp output is recognised (its first 4 KiB): a file that matches none of these is not
# ours, and replacing it needs --force. Marks are specific (a README that mentions ppclmp is not ours).
_MARKS = (b'"generator": "ppclmp', b'"generator":"ppclmp', b"<title>ppclmp report", b"# generator: ppclmp")
_FIRST_LINES = ("valid gait cycle (", "invalid gait: ", "optimum (f=", "optimize: ", "# Sensitivity analysis",
                "t_s,theta11_deg,", "quantity,")
_SECOND_LINES = ("events: ", "times: ")


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def is_through(target: str | os.PathLike) -> bool:
    """True for a target written through: standard output, or an existing non-regular file."""
    if os.fspath(target) == STDOUT:
        return True
    try:
        st = os.stat(target)
    except OSError:
        return False
    return not stat.S_ISREG(st.st_mode) and not stat.S_ISDIR(st.st_mode)


def looks_ours(path: str | os.PathLike) -> bool:
    """True when `path` is empty or looks like something ppclmp wrote (see the marks above)."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(4096)
    except OSError:
        return False
    if not head:
        return True
    if head.startswith(b"\x89MCAP0"):
        return b"ppclmp" in head  # the writer's library field: "ppclmp ingest"
    if head.startswith((b"RRF", b"PAR1")):  # a Rerun recording, a Parquet file (sweep results)
        return True
    if any(m in head for m in _MARKS):
        return True
    lines = head.decode("utf-8", "replace").splitlines()
    first = lines[0] if lines else ""
    return (first.startswith(_FIRST_LINES) or re.match(r".*: \d+ events \(\d+ valid\) from ", first) is not None
            or (len(lines) > 1 and lines[1].startswith(_SECOND_LINES)))


def _existing_ancestor(p: Path) -> Path:
    p = p.absolute()
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def check_output(target: str | os.PathLike, option: str, *, force: bool = False, inputs: Iterable = ()) -> None:
    """Raise UsageError (one line: option, path, what is wrong, what to do) unless `target` can be
    written; see the module docstring."""
    name = os.fspath(target)
    if name == STDOUT:
        return
    where = f"{option} {name}"
    p = Path(name)
    if p.is_dir():
        raise UsageError(f"{where}: is a folder; expected a file name (e.g. {Path(name) / ('out' + (p.suffix or '.txt'))})")
    if is_through(p):
        if not os.access(p, os.W_OK):
            raise UsageError(f"{where}: not writable")
        return
    for i in inputs:
        try:
            if i is not None and p.exists() and os.path.samefile(p, i):
                if not force:
                    raise UsageError(f"{where}: is the input; refusing to overwrite it (give another name, or --force)")
        except OSError:
            pass
    if p.exists() and not force and not looks_ours(p):
        raise UsageError(f"{where}: exists and does not look like a ppclmp output; refusing to overwrite it (--force to replace it)")
    anc = _existing_ancestor(p.parent)
    if not anc.is_dir():
        raise UsageError(f"{where}: {anc} is not a folder")
    try:
        fd, probe = tempfile.mkstemp(prefix=".ppclmp-probe.", dir=anc)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise UsageError(f"{where}: cannot write in {anc} ({exc.strerror or exc})") from None
    if p.exists() and not os.access(p, os.W_OK) and os.geteuid() != 0:
        # a read-only file in a writable folder would still be replaced by rename; say so instead
        raise UsageError(f"{where}: the file is read-only")


def _copy_through(src: Path, target: str) -> None:
    """Write the finished bytes of `src` into `target` (stdout, a FIFO, a device)."""
    if target == STDOUT:
        out = sys.stdout
        out.flush()
        buf = getattr(out, "buffer", None)
        with open(src, "rb") as fh:
            if buf is None:  # a text-only stream (e.g. contextlib.redirect_stdout to a StringIO)
                out.write(fh.read().decode())
            else:
                shutil.copyfileobj(fh, buf)
                buf.flush()
        out.flush()
        return
    try:
        with open(src, "rb") as fh, open(target, "wb") as out:
            shutil.copyfileobj(fh, out)
    except OSError as exc:  # e.g. /dev/full: ENOSPC; name the target, not our temporary
        raise OSError(exc.errno, exc.strerror, target) from None


def _temporary(target: Path) -> Path:
    """An empty temporary file beside `target` (or in the temporary folder for a write-through one)."""
    if is_through(target):
        fd, tmp = tempfile.mkstemp(prefix=".ppclmp.", suffix=".part")
    else:
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".part", dir=target.parent)
    os.close(fd)
    return Path(tmp)


def _place(tmp: Path, target: Path) -> None:
    """Move a finished temporary onto `target` (rename), or copy it through a non-regular target."""
    if is_through(target):
        try:
            _copy_through(tmp, os.fspath(target))
        finally:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)
        return
    # mkstemp makes the file 0600; give it the mode an ordinary open() would (or the old file's).
    os.chmod(tmp, target.stat().st_mode & 0o7777 if target.exists() else 0o666 & ~_umask())
    os.replace(tmp, target)


@contextlib.contextmanager
def atomic_path(target: str | os.PathLike):
    """Yield a temporary path for `target`; on success move it into place (rename, or write
    through a non-regular target), else delete it. A folder as target is a UsageError."""
    target = Path(target)
    if os.fspath(target) != STDOUT and target.is_dir():
        raise UsageError(f"{target}: is a folder; expected a file name")
    tmp = _temporary(target)
    try:
        yield tmp
        from .interrupt import deferred

        with deferred():
            _place(tmp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def write_text_atomic(target: str | os.PathLike, text: str) -> None:
    with atomic_path(target) as tmp:
        tmp.write_text(text)


@dataclass
class Output:
    """One declared output: where (`path`, ``"-"`` for stdout), which option named it, and the
    function that writes its content into a given (temporary) path, set once the work is done."""

    path: str
    option: str
    render: Callable[[Path], None] | None = None


class OutputSet:
    """A command's outputs: `add` checks each at once (before any work); `commit` renders them all
    into temporaries and moves them into place together (see the module docstring)."""

    def __init__(self, *, force: bool = False, inputs: Iterable = ()):
        self.force = force
        self.inputs = [i for i in inputs if i is not None]
        self.items: list[Output] = []

    def add(self, path: str | os.PathLike | None, option: str, render: Callable[[Path], None] | None = None) -> Output | None:
        if path is None:
            return None
        path = os.fspath(path)
        check_output(path, option, force=self.force, inputs=self.inputs)
        for o in self.items:
            if o.path != STDOUT and path != STDOUT and os.path.abspath(o.path) == os.path.abspath(path):
                raise UsageError(f"{option} {path}: also given to {o.option}; expected two different files")
        out = Output(path, option, render)
        self.items.append(out)
        return out

    def commit(self) -> None:
        """Render every output into a temporary, then move all into place (Ctrl-C held meanwhile)."""
        from .interrupt import deferred

        temps: list[tuple[Output, Path]] = []
        try:
            for o in self.items:
                if o.render is None:
                    raise RuntimeError(f"output {o.option} {o.path}: no renderer was set")
                tmp = _temporary(Path(o.path))
                temps.append((o, tmp))
                o.render(tmp)
            with deferred(), _locked({Path(o.path).absolute().parent for o, _ in temps if not is_through(o.path)}):
                # regular files first (renames: cannot fail half-way in practice), then the
                # write-through targets (stdout last: it is what a caller reads to know we are done)
                order = sorted(temps, key=lambda ot: (is_through(ot[0].path), ot[0].path == STDOUT))
                for o, tmp in order:
                    _place(tmp, Path(o.path))
        finally:
            for _, tmp in temps:
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(tmp)


@contextlib.contextmanager
def _locked(folders):
    """flock each folder (sorted, so two commits never deadlock) while outputs are moved in."""
    fds = []
    try:
        for d in sorted(folders):
            try:
                fd = os.open(d, os.O_RDONLY)
            except OSError:
                continue
            fds.append(fd)
            with contextlib.suppress(OSError):
                fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        for fd in fds:
            with contextlib.suppress(OSError):
                fcntl.flock(fd, fcntl.LOCK_UN)
            os.close(fd)
