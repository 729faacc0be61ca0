"""Every figure lrsel draws has tick labels that do not run into one another, and axes
that say what they show and in which unit."""

import math

import matplotlib
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from lrsel.cli import main
from lrsel.mismatch import plot_scans
from lrsel.plotting import EFFECT_AXES, effect_axis, plot_runs
from lrsel.spec import load_spec
from lrsel.variants import EFFECTS

matplotlib.use("Agg")


def _overlaps(boxes, horizontal: bool) -> list[tuple[int, int]]:
    lo, hi = ("x0", "x1") if horizontal else ("y0", "y1")
    boxes = sorted(boxes, key=lambda b: getattr(b, lo))
    return [
        (i, i + 1)
        for i in range(len(boxes) - 1)
        if getattr(boxes[i], hi) > getattr(boxes[i + 1], lo) + 0.5
    ]


def assert_readable(fig: Figure) -> None:
    """Tick labels of every axis (secondary ones included) apart, axis labels present."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    axes = [a for ax in fig.axes for a in (ax, *ax.child_axes)]
    for ax in axes:
        for axis, horizontal in ((ax.xaxis, True), (ax.yaxis, False)):
            if not axis.get_visible():
                continue
            labels = [t for t in axis.get_ticklabels() if t.get_visible() and t.get_text()]
            boxes = [t.get_window_extent(renderer) for t in labels]
            texts = [t.get_text() for t in labels]
            assert not _overlaps(boxes, horizontal), f"tick labels collide: {texts}"
            if labels:
                assert axis.get_label_text(), f"unlabelled axis with ticks {texts}"


@pytest.fixture
def figures(monkeypatch):
    """Every figure saved during the test, checked by ``assert_readable`` before it is."""
    saved = []
    original = Figure.savefig

    def checked(self, *args, **kwargs):
        assert_readable(self)
        saved.append(self)
        return original(self, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", checked)
    return saved


def _rows(effect, values, magnitudes, relearn=False):
    rows = []
    for agent, base in (("vgbp-lstd", -1065.0), ("vgbp-td", -2464.0)):
        for v, m in zip(values, magnitudes, strict=True):
            ret = base * (1 + 2 * m / max(magnitudes))
            row = {
                "agent": agent, "variant": f"{effect}={v}", "effect": effect, "magnitude": m,
                "transfer_mean": ret, "transfer_ci95_low": ret * 1.2,
                "transfer_ci95_high": ret * 0.8,
            }  # fmt: skip
            if relearn:
                row |= {"relearn_final": ret, "relearn_ci95_low": ret, "relearn_ci95_high": ret}
            rows.append(row)
    return rows


def test_mismatch_scan_figures_have_readable_ticks_and_units(tmp_path, figures):
    """The scans of the mismatch study: friction added in N m (whose ticks used to read
    0.00000.00050.0010...), as a scale, sensor noise, delay."""
    rows = (
        _rows("friction", ["0", "0.0005", "0.001", "0.002", "0.004"], [0, 5e-4, 1e-3, 2e-3, 4e-3])
        + _rows("noise", ["0:0", "0.002:0.05", "0.005:0.1", "0.02:0.4"], [0, 2e-3, 5e-3, 2e-2])
        + _rows("delay", ["0", "1", "2", "3"], [0, 1, 2, 3], relearn=True)
    )
    paths = plot_scans(rows, tmp_path, "pendulum-swingup")
    assert [p.name for p in paths] == ["scan_delay.png", "scan_friction.png", "scan_noise.png"]
    labels = {fig.axes[0].get_xlabel(): fig for fig in figures}
    assert set(labels) == {
        "action delay (control steps)",
        "added Coulomb friction (mN m)",
        "sensor noise σ of theta (mrad)",
    }
    friction = labels["added Coulomb friction (mN m)"].axes[0]
    assert list(friction.lines[0].get_xdata()) == pytest.approx([0, 0.5, 1, 2, 4])
    assert len(labels["action delay (control steps)"].axes) == 2  # transfer and relearn
    for fig in figures:
        assert fig.axes[0].get_ylabel() == "return per trial (sum of rewards)"

    figures.clear()
    plot_scans(_rows("friction", ["1x", "1.5x", "2x", "3x"], [1, 1.5, 2, 3]), tmp_path)
    assert figures[0].axes[0].get_xlabel() == "Coulomb friction (× nominal)"


def test_every_effect_has_an_axis_with_a_unit():
    assert set(EFFECT_AXES) == set(EFFECTS)
    spec = load_spec("arm-regulator")
    for effect in EFFECTS:
        label, scale = effect_axis(effect, ["1"], [1.0], spec)
        assert label.endswith(")") and "(" in label and math.isfinite(scale)
    assert effect_axis("quantisation", ["0.5deg", "1deg"], [0.5, 1.0]) == (
        "encoder resolution (deg)",
        1.0,
    )
    assert effect_axis("backlash", ["0.01", "0.03"], [0.01, 0.03]) == (
        "backlash half-width δ (mrad)",
        1000.0,
    )
    assert effect_axis("control_period", ["0.01", "0.05"], [0.01, 0.05])[0] == (
        "control period (ms)"
    )


def test_learning_curve_figures_are_readable(tmp_path, figures):
    run = tmp_path / "run"
    args = ["run", "pendulum-swingup", "--agent", "random", "--trials", "25", "--reps", "2"]
    assert main([*args, "--workers", "1", "--quiet", "--out", str(run)]) == 0
    plot_runs([run], tmp_path / "curve.png")
    plot_runs([run], tmp_path / "score.png", normalised=True)
    (curve, score) = figures
    assert curve.axes[0].get_xlabel() == "trial number"
    assert curve.axes[0].get_ylabel() == "return per trial (sum of rewards)"
    assert score.axes[0].get_ylabel() == "normalised score (0 zero action, 1 optimum)"
    top = curve.axes[0].child_axes[0]
    assert top.get_xlabel() == "interaction time (min)"


def test_the_checker_catches_colliding_ticks():
    """The friction scan figure as it was drawn before: matplotlib's default ticks at its
    magnitudes in N m."""
    fig = Figure(figsize=(5.5, 4))
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    ax.plot([0, 5e-4, 1e-3, 2e-3, 4e-3], [-1000, -1100, -1800, -2100, -4000], "o-")
    ax.set_xlabel("friction")
    ax.set_ylabel("return per trial")
    fig.tight_layout()
    with pytest.raises(AssertionError, match="collide"):
        assert_readable(fig)


@pytest.mark.slow
def test_compare_figure_is_readable(tmp_path, figures):
    from lrsel.plotting import plot_compare
    from lrsel.results import compare_rows

    for agent in ("zero", "random"):
        args = ["run", "pendulum-swingup", "--agent", agent, "--trials", "12", "--reps", "2"]
        assert main([*args, "--workers", "1", "--quiet", "--out", str(tmp_path / agent)]) == 0
    rows = compare_rows([tmp_path / "zero", tmp_path / "random"])
    assert [r["greedy_return"] is None for r in rows] == [False, True]  # random: no greedy
    plot_compare(rows, tmp_path / "compare.png")
    (fig,) = figures
    curves, per_run = fig.axes[:2]
    assert curves.get_xlabel() == "trial number"
    assert per_run.get_xlabel() == "return per trial (sum of rewards)"
    assert [t.get_text() for t in per_run.get_yticklabels()] == ["zero", "random"]
