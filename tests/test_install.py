"""A wheel installed into a fresh venv works from an empty folder with an empty HOME: the
models, tasks and shipped references are inside it, and every summary has its score."""

import csv
import json
import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
BUILD_INPUTS = ("pyproject.toml", "setup.py", "README.md", "lrsel", "models", "tasks")


def _run(args, **kwargs) -> subprocess.CompletedProcess:
    proc = subprocess.run(args, capture_output=True, text=True, timeout=600, **kwargs)
    assert proc.returncode == 0, f"{args}\n{proc.stdout}\n{proc.stderr}"
    return proc


def _install_wheel(tmp: Path) -> Path:
    """Build the wheel from a copy of the sources, install it alone into a new venv whose
    dependencies come from this interpreter's site-packages; returns the venv's python."""
    src = tmp / "src"
    src.mkdir()
    for name in BUILD_INPUTS:
        if (ROOT / name).is_dir():
            shutil.copytree(ROOT / name, src / name, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            shutil.copy2(ROOT / name, src / name)
    _run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", tmp / "dist", src])
    (wheel,) = (tmp / "dist").glob("lrsel-*.whl")
    venv = tmp / "venv"
    _run([sys.executable, "-m", "venv", "--without-pip", venv])
    python = venv / "bin" / "python"
    pip = [sys.executable, "-m", "pip", "--python", python, "install", "-q", "--no-deps"]
    _run([*pip, "--no-index", wheel])
    # Only now: had pip seen this interpreter's site-packages, where CI installs lrsel itself,
    # it would have found the same version "already satisfied" and installed nothing.
    site = _run([python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"])
    deps = {sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]}
    (Path(site.stdout.strip()) / "lrsel_test_deps.pth").write_text("\n".join(sorted(deps)) + "\n")
    return python


def test_wheel_in_a_fresh_venv_scores_both_tasks_from_an_empty_folder(tmp_path):
    python = _install_wheel(tmp_path)
    home, work = tmp_path / "home", tmp_path / "work"
    home.mkdir()
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "XDG_CACHE_HOME")} | {
        "HOME": str(home)
    }
    where = _run(
        [python, "-c", "import lrsel, lrsel.reference.store as s; print(lrsel.__file__); "
         "print(s.SHIPPED_DIR)"],
        cwd=work, env=env,
    ).stdout.split()  # fmt: skip
    assert all(p.startswith(str(tmp_path / "venv")) for p in where)  # the wheel, not the sources
    shipped = Path(where[1])

    lrsel_cli = python.parent / "lrsel"
    for task, trials in (("pendulum-swingup", 3), ("arm-regulator", 4)):
        out = work / task
        _run(
            [lrsel_cli, "run", task, "--agent", "random", "--trials", str(trials),
             "--workers", "1", "--quiet", "--out", out],
            cwd=work, env=env,
        )  # fmt: skip
        summary = json.loads((out / "summary.json").read_text())
        per_start = json.loads((shipped / f"{task}__nominal.json").read_text())["summary"]
        opt = np.array(per_start["per_start"]["optimum_return"])
        zero = np.array(per_start["per_start"]["zero_return"])
        with open(out / "rep-000.csv") as f:
            returns = np.array([float(row["return"]) for row in csv.DictReader(f)])
        k = np.arange(trials) % len(opt)
        expected = (returns - zero[k]) / (opt[k] - zero[k])
        np.testing.assert_allclose(summary["normalised_score_per_trial"], expected, atol=1e-6)
        assert np.isfinite(summary["final_normalised_score"])

    optimum = _run(
        [python, "-c", "from lrsel.reference.compute import cached_reference; "
         "print(cached_reference('pendulum-swingup')['optimum_return'])"],
        cwd=work, env=env,
    ).stdout  # fmt: skip
    assert round(float(optimum), 1) == -698.7
    assert sorted(p.name for p in work.iterdir()) == ["arm-regulator", "pendulum-swingup"]
    assert not (home / ".cache" / "lrsel").exists()  # nothing had to be computed
