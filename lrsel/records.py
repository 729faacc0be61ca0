"""Writing results safely (temporary file, then rename) and describing the software used.

Every JSON file lrsel writes goes through ``json_text``/``write_json``: strict JSON (RFC 8259)
that any parser reads, with ``null`` where a number is undefined (NaN) or infinite, never
the ``NaN``/``Infinity`` tokens Python's ``json`` writes by default.

Files get the permissions of any file the user creates (0666 less the umask), not the 0600
of ``tempfile.mkstemp``, so collaborators can read runs where the umask allows it.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import platform
import sys
import tempfile
from collections.abc import Iterable, Sequence
from importlib import metadata
from pathlib import Path
from typing import Any

from lrsel.errors import UserError

_PACKAGES = ("lrsel", "mujoco", "dm-control", "dm-env", "numpy", "scipy", "rerun-sdk", "numba")


def _umask() -> int:
    """The process umask, from /proc where it can be read without setting it (setting it to
    read it would race with other threads creating files)."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` so that a reader sees the old file or the new, never half."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.fchmod(fd, 0o666 & ~_umask())
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` atomically (see ``atomic_write_bytes``)."""
    atomic_write_bytes(path, text.encode())


def check_writable(folder: Path) -> None:
    """``UserError`` unless files can be written in ``folder`` (or it can be created): tried
    by creating and removing a temporary folder in the nearest existing ancestor, which also
    catches what permission bits do not show (read-only or special file systems)."""
    folder = Path(folder).absolute()
    base = next(p for p in (folder, *folder.parents) if p.exists())
    if not base.is_dir():
        raise UserError(f"cannot write to {folder}: {base} is not a folder")
    try:
        os.rmdir(tempfile.mkdtemp(dir=base, prefix=".lrsel-probe-"))
    except OSError as exc:
        raise UserError(f"cannot write to {folder}: {exc.strerror} ({base})") from None


def write_csv(path: Path, header: Sequence[str], rows: Iterable[Sequence[Any]]) -> None:
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(header)
    writer.writerows(rows)
    atomic_write_text(path, buf.getvalue())


def strict(data: Any) -> Any:
    """``data`` with every non-finite float (NaN, ±inf) replaced by ``None``, NumPy scalars
    and arrays turned into Python numbers and lists, tuples into lists and ``Path`` objects
    into strings: what strict JSON can hold."""
    if isinstance(data, float):
        return data if math.isfinite(data) else None
    if isinstance(data, dict):
        return {str(k) if not isinstance(k, str) else k: strict(v) for k, v in data.items()}
    if isinstance(data, (list, tuple)):
        return [strict(v) for v in data]
    if isinstance(data, (str, int, bool)) or data is None:
        return data
    if hasattr(data, "tolist"):  # NumPy arrays and scalars
        return strict(data.tolist())
    if isinstance(data, Path):
        return str(data)
    return str(data)


def json_text(data: Any, indent: int | None = 2) -> str:
    """Strict JSON text of ``data`` (see ``strict``); ``indent=None``: compact, one line."""
    separators = (",", ":") if indent is None else None
    return json.dumps(strict(data), indent=indent, separators=separators, allow_nan=False)


def write_json(path: Path, data: Any, indent: int | None = 2) -> None:
    """Write ``data`` as strict JSON (``json_text``), atomically, ending in a newline."""
    atomic_write_text(path, json_text(data, indent) + "\n")


def package_versions() -> dict[str, str]:
    versions = {"python": sys.version.split()[0], "platform": platform.platform()}
    for name in _PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = "not installed"
    return versions


def machine_description() -> dict[str, str]:
    """What decides a result's last bits besides the package versions: the CPU, the SIMD
    targets NumPy dispatches to on it and the kernels each loaded OpenBLAS chose.

    NumPy picks its loops (``exp``, reductions, ``argpartition``) by the CPU's instruction
    set at import (``X86_V3`` = AVX2, ``X86_V4`` = AVX-512) and OpenBLAS its kernels by CPU
    model; the rounding differs between them, so the same seed gives the same curve bit for
    bit only where these match. Both honour their switches (``NPY_DISABLE_CPU_FEATURES``,
    ``OPENBLAS_CORETYPE``), which is what is reported: the kernels in use, not the CPU's
    capabilities.
    """
    import numpy as np
    import scipy.linalg  # noqa: F401 - loads SciPy's OpenBLAS, so that it is listed
    from threadpoolctl import threadpool_info

    try:
        simd = np.show_config(mode="dicts")["SIMD Extensions"]
        targets = " ".join(simd["baseline"] + simd["found"])
    except (KeyError, TypeError):  # a NumPy without the introspection dict
        targets = "unknown"
    blas = [
        f"{lib.get('internal_api')} {lib.get('version')} {lib.get('architecture', '')}".strip()
        + f" ({Path(lib.get('filepath', '')).parent.name})"
        for lib in threadpool_info()
        if lib.get("user_api") == "blas"
    ]
    return {
        "cpu": _cpu_model(),
        "numpy_simd": targets,
        "blas": "; ".join(sorted(blas)) or "none loaded",
    }


def _cpu_model() -> str:
    """The CPU's model name (Linux: /proc/cpuinfo), else what ``platform`` knows."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown"
