"""Pictures of a recording taken by rerun's own viewer, without a display.

``snapshot`` starts the installed ``rerun`` viewer headless (``rerun.Viewer.spawn(headless=
True)``: an offscreen window driven over gRPC), opens the ``.rrd`` with its blueprint, puts
the time cursor where asked, and returns the viewer's own screenshot as PNG bytes together
with the views' reports of what they could not show. It needs a Vulkan adapter; on a machine
without a GPU, Mesa's software one (Debian/Ubuntu: ``apt-get install mesa-vulkan-drivers``).
The viewer follows its own default theme (dark). ``scripts/rerun_screenshots.py`` makes the
README's pictures with it.
"""

from __future__ import annotations

import glob
import socket
import time
from pathlib import Path

from lrsel.inspect.sinks import viewer_executable

__all__ = ["missing", "snapshot"]

VULKAN_ICDS = ("/usr/share/vulkan/icd.d/*.json", "/etc/vulkan/icd.d/*.json")
TOAST_S = 7.0  # the viewer's "Headless viewer running" notification is gone after this, s


def missing() -> str | None:
    """Why ``snapshot`` cannot run here (no viewer executable, no Vulkan driver), or None."""
    if viewer_executable() is None:
        return "no 'rerun' viewer executable on PATH or beside python"
    if not any(glob.glob(pattern) for pattern in VULKAN_ICDS):
        return "no Vulkan driver (install mesa-vulkan-drivers for a software one)"
    return None


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def snapshot(
    rrd: Path,
    *,
    timeline: str = "trial",
    time_value: int | None = None,
    size: tuple[int, int] = (1600, 1000),
    max_size: int | None = None,
    settle_s: float = 1.0,
) -> tuple[bytes, dict[str, list]]:
    """The viewer's PNG of ``rrd`` at ``time_value`` on ``timeline`` (default: its end),
    paused, in a ``size`` window (logical points); and view name → the view's reports
    (empty lists when every view shows its data)."""
    import rerun as rr

    started = time.monotonic()
    viewer = rr.Viewer.spawn(
        headless=True,
        port=_free_port(),
        executable_path=viewer_executable(),
        extra_args=["--window-size", f"{size[0]}x{size[1]}"],
    )
    try:
        viewer.open(str(Path(rrd).resolve()))
        state = viewer.get_state()
        [recording] = state.recordings
        if time_value is None:
            [line] = [t for t in recording.timelines if t.name == timeline]
            time_value = line.end
        viewer.set_time(timeline, sequence=int(time_value), play_state="paused")
        # let the views upload what the new time shows, and the start-up toast fade
        time.sleep(max(settle_s, TOAST_S - (time.monotonic() - started)))
        png = viewer.take_screenshot(max_size=max_size)
        reports = {v.name: list(v.reports) for v in viewer.get_state().views}
    finally:
        viewer.quit()
    return png, reports
