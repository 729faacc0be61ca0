"""The machine description runs record: the kernels NumPy and OpenBLAS use, not the CPU's
capabilities (a run made with a switch set must say so, since its last bits follow it)."""

import json
import os
import platform
import subprocess
import sys

import numpy as np
import pytest

from lrsel.records import machine_description

x86_only = pytest.mark.skipif(
    platform.machine() not in ("x86_64", "AMD64"), reason="x86 kernel names"
)


def described(**env: str) -> dict[str, str]:
    """machine_description() in a fresh interpreter with ``env`` set before NumPy loads."""
    code = "import json; from lrsel.records import machine_description as m; print(json.dumps(m()))"
    out = subprocess.run(
        [sys.executable, "-c", code], env={**os.environ, **env},
        capture_output=True, text=True, check=True,
    )  # fmt: skip
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_description_names_the_cpu_the_simd_targets_and_every_blas():
    d = machine_description()
    assert set(d) == {"cpu", "numpy_simd", "blas"}
    assert d["cpu"] and d["cpu"] != "unknown"
    simd = np.show_config(mode="dicts")["SIMD Extensions"]
    assert d["numpy_simd"].split() == simd["baseline"] + simd["found"]
    # NumPy's and SciPy's wheels each bundle an OpenBLAS: both are listed, by folder
    libs = d["blas"].split("; ")
    assert any("(numpy.libs)" in lib for lib in libs), d["blas"]
    assert any("(scipy.libs)" in lib for lib in libs), d["blas"]


@x86_only
def test_a_forced_openblas_core_is_what_is_reported():
    forced = described(OPENBLAS_CORETYPE="Sandybridge")
    for lib in forced["blas"].split("; "):
        assert lib.startswith("openblas ") and " Sandybridge (" in lib, forced["blas"]


@x86_only
def test_a_disabled_numpy_target_is_left_out():
    found = np.show_config(mode="dicts")["SIMD Extensions"]["found"]
    assert found, "an x86-64 NumPy wheel dispatches to AVX2 at least"
    top = found[-1]
    d = described(NPY_DISABLE_CPU_FEATURES=top)
    assert top not in d["numpy_simd"].split()
    assert top in machine_description()["numpy_simd"].split()
