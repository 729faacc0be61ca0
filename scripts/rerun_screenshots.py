"""The README's pictures of the rerun view, taken by rerun's own (headless) viewer.

They are taken from real recordings of the README's commands.

For each task: ``lrsel run TASK --agent A --trials N --rerun FILE.rrd`` (the command a user
runs), then ``lrsel.inspect.snapshot`` opens the file in the installed viewer, puts the
cursor on the last trial of the ``trial`` timeline and saves the viewer's screenshot,
reduced to a 256-colour PNG. Needs a Vulkan driver (``apt-get install mesa-vulkan-drivers``
on a machine without a GPU).

    python scripts/rerun_screenshots.py [--out docs/images] [--keep DIR]
"""

from __future__ import annotations

import argparse
import io
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from PIL import Image

from lrsel.inspect.snapshot import missing, snapshot

CASES = [  # (task, agent, trials, picture)
    ("pendulum-swingup", "vgbp-lstd", 200, "rerun-pendulum.png"),
    ("arm-regulator", "vgbp-llr", 100, "rerun-arm.png"),
]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("docs/images"), help="picture folder")
    parser.add_argument("--keep", type=Path, help="keep the recordings (.rrd) in this folder")
    parser.add_argument("--width", type=int, default=1400, help="picture width, px")
    args = parser.parse_args()
    if (reason := missing()) is not None:
        sys.exit(f"rerun_screenshots: {reason}")
    args.out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        folder = args.keep or Path(tmp)
        folder.mkdir(parents=True, exist_ok=True)
        for task, agent, trials, picture in CASES:
            rrd = folder / f"{task}.rrd"
            run = [sys.executable, "-m", "lrsel.cli", "run", task, "--agent", agent]
            run += ["--trials", str(trials), "--quiet", "--out", str(Path(tmp) / task)]
            if subprocess.run([*run, "--rerun", str(rrd), "--force"], env=os.environ).returncode:
                sys.exit(f"rerun_screenshots: {' '.join(run[1:])} failed")
            png, reports = snapshot(rrd, max_size=args.width)
            for view, problems in reports.items():
                if problems:
                    print(f"{task}: view {view!r}: {problems}", file=sys.stderr)
            image = Image.open(io.BytesIO(png)).convert("RGB")
            image = image.quantize(256, method=Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE)
            image.save(args.out / picture, optimize=True)
            size = (args.out / picture).stat().st_size / 1e3
            print(f"{args.out / picture}: {image.width}×{image.height}, {size:.0f} kB")


if __name__ == "__main__":
    main()
