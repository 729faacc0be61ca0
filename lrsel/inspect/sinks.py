"""Where a recording goes: ``--rerun FILE.rrd | spawn | connect[=ADDR]``, checked before a run.

``parse_sink`` turns the option into a ``Sink`` (a ``UserError`` for a malformed one);
``prepare_sink`` runs in the main process before the run starts: it checks that a file can be
written (an existing one only with ``force``), starts a viewer for ``spawn`` (refusing in one
line when there is no display), and probes a ``connect`` address, returning ``None`` with a
warning when nothing listens there (the run then goes ahead without streaming). Only
``prepare_sink`` of a ``spawn`` imports rerun.
"""

from __future__ import annotations

import os
import shutil
import socket
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import urlsplit

from lrsel.errors import UserError

__all__ = [
    "DEFAULT_URL",
    "Sink",
    "listening",
    "parse_sink",
    "prepare_sink",
    "viewer_executable",
    "warn",
]

DEFAULT_PORT = 9876
DEFAULT_URL = f"rerun+http://127.0.0.1:{DEFAULT_PORT}/proxy"


def warn(message: str) -> None:
    """One warning line on stderr (the run goes on)."""
    print(f"lrsel: warning: {message}", file=sys.stderr, flush=True)


@dataclass(frozen=True)
class Sink:
    """``kind`` "file" (``target`` an absolute .rrd path), "connect" (a rerun gRPC URL) or
    "spawn" (``target`` the URL the new viewer will listen on)."""

    kind: str
    target: str


def _url(addr: str) -> str:
    """``HOST:PORT``, ``:PORT``, ``PORT`` or a full ``rerun+http://HOST:PORT/proxy`` URL."""
    if "://" in addr:
        url = urlsplit(addr)
        if url.scheme not in ("rerun", "rerun+http", "rerun+https") or url.port is None:
            raise UserError(f"--rerun connect={addr}: expected rerun+http://HOST:PORT/proxy")
        return addr
    host, _, port = addr.rpartition(":")
    if not port.isdigit() or not 0 < int(port) < 65536:
        raise UserError(f"--rerun connect={addr}: expected HOST:PORT, e.g. 127.0.0.1:9876")
    return f"rerun+http://{host or '127.0.0.1'}:{port}/proxy"


def parse_sink(text: str) -> Sink:
    """``FILE.rrd`` | ``spawn`` | ``connect`` | ``connect=ADDR`` → ``Sink``."""
    if text == "spawn":
        return Sink("spawn", DEFAULT_URL)
    if text == "connect":
        return Sink("connect", DEFAULT_URL)
    if text.startswith("connect="):
        return Sink("connect", _url(text.partition("=")[2]))
    if Path(text).suffix != ".rrd":
        raise UserError(f"--rerun expects FILE.rrd, spawn or connect[=HOST:PORT], got {text!r}")
    return Sink("file", str(Path(text).expanduser().resolve()))


def listening(url: str, timeout: float = 1.0) -> bool:
    """True if something accepts TCP connections at the URL's host and port."""
    u = urlsplit(url)
    try:
        socket.create_connection((u.hostname or "127.0.0.1", u.port), timeout=timeout).close()
    except OSError:
        return False
    return True


def _check_writable(path: Path) -> None:
    """A ``UserError`` unless ``path`` can be created or overwritten (checked by opening it)."""
    if path.is_dir():
        raise UserError(f"--rerun {path}: is a folder, expected a .rrd file")
    existed = path.exists()
    parent = next(p for p in path.parents if p.exists())
    if not parent.is_dir():
        raise UserError(f"--rerun {path}: {parent} is not a folder")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(path, "ab"):
            pass
    except OSError as exc:
        raise UserError(f"--rerun {path}: cannot write the recording: {exc.strerror}") from None
    if not existed:
        path.unlink()


def viewer_executable() -> str | None:
    """The ``rerun`` viewer: on PATH, else next to this Python (the venv's bin)."""
    found = shutil.which("rerun")
    beside = Path(sys.executable).parent / "rerun"
    return found or (str(beside) if beside.is_file() else None)


def _spawn(url: str, wait_s: float = 15.0) -> None:
    """Start a detached viewer listening at ``url``; ``UserError`` if it cannot start."""
    if sys.platform.startswith("linux") and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    ):
        raise UserError(
            "--rerun spawn needs a display (neither DISPLAY nor WAYLAND_DISPLAY is set); "
            "record with --rerun FILE.rrd and open it with 'rerun FILE.rrd' where there is one"
        )
    exe = viewer_executable()
    if exe is None:
        raise UserError("--rerun spawn: no 'rerun' viewer executable on PATH or beside python")
    if not listening(url):
        import rerun as rr

        rr.spawn(port=urlsplit(url).port, connect=False, executable_path=exe)
        deadline = time.monotonic() + wait_s
        while not listening(url, 0.2):
            if time.monotonic() > deadline:
                raise UserError(f"--rerun spawn: the viewer did not start within {wait_s:.0f} s")
            time.sleep(0.2)


def prepare_sink(sink: Sink, force: bool = False) -> Sink | None:
    """Check ``sink`` before a run (see the module docstring); ``None``: stream nowhere.
    An existing recording file is only overwritten with ``force``."""
    if sink.kind == "file":
        if Path(sink.target).is_file() and not force:
            raise UserError(f"--rerun {sink.target} exists; add --force to overwrite it")
        _check_writable(Path(sink.target))
        return sink
    if sink.kind == "spawn":
        _spawn(sink.target)
        return Sink("connect", sink.target)
    if not listening(sink.target):
        warn(
            f"no rerun viewer listening at {sink.target}; the run goes ahead without "
            "streaming (start 'rerun' first, or record with --rerun FILE.rrd)"
        )
        return None
    return sink
