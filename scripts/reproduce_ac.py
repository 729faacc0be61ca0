"""Reproduce the actor-critic claims of thesis chapters 4 and 8: docs/results/actor-critic.md.

Runs (continuable: every study is an lrsel run folder under --out; finished repetitions are
kept and running the script again continues the others):
  table 4-4 agents: vac-lstd, nac-lstd, vac-td, nac-td (unnormalised and normalised), and
                    sac (TD and LSTD critics), vgbp-lstd for chapter 8;
  Table 4-3:        VAC with η_F ∈ {0, 0.999, 1} and their tuned parameters (0.9 = vac);
  divergence:       unnormalised NAC (α_a = 1e-6, 0.3; η_c = 0), unnormalised TD-NAC with
                    η_c ∈ {0.5, 0.95};
  Fig. 4-8:         one trial of VAC at ϑ = 0 without actor updates, n seeds, every gradient;
  setup (C4.12, C4.23-C4.25, C8.3-C8.5): VAC and NAC on the `setup` twin, VGBP-LSTD on it
                    with predictor=model;
  vac-sweep:        C8.6-C8.11, a one-at-a-time VAC sweep (lrsel.sweep; VAC_SWEEP) at
                    --sweep-reps x --sweep-trials.

    python scripts/reproduce_ac.py                # the budget run: see --reps/--trials
    python scripts/reproduce_ac.py --full         # the thesis' 48 x 200 (sweeps too)
    python scripts/reproduce_ac.py --report-only  # rewrite the document from the folders
    python scripts/reproduce_ac.py --only vac-sweep --sweep-reps 10 --sweep-trials 100

Cost: a VAC trial takes about 0.7-1 s of one core on the shared machine (VGBP-LSTD about
0.4-0.6 s), so the sweep's 15 points cost 15 x sweep-reps x sweep-trials trials: about 3.5
CPU-hours at 10 x 100, 14 at THESIS-AC §10's 20 x 200. A sweep folder is tied to its trial
count and seed (another --sweep-trials needs another --out); more --sweep-reps continue it.
The document is written from the finished files of each study's own configuration, so
--report-only must be given the same --trials, --div-trials and --sweep-trials as the runs
(another trial count is another configuration and shows as "not run"); the repetitions are
whatever finished files there are.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy import stats

import lrsel
from lrsel.agents import Agent, agent_class
from lrsel.analysis import first_trial_with, read_repetitions
from lrsel.errors import UserError
from lrsel.experiment import RunConfig
from lrsel.jobs import Job, JobRunner
from lrsel.runs import Run, write_summary
from lrsel.spec import load_spec
from lrsel.sweep import Sweep, run_sweep

PEND = "pendulum-swingup"
ROOT = Path(__file__).resolve().parent.parent
ZERO_RETURN = -4934.8  # THESIS-AC 0.6
PERIOD = 0.03


@dataclass(frozen=True)
class Study:
    name: str
    agent: str
    trials: int
    reps: int
    overrides: dict = field(default_factory=dict)
    save_agents: bool = False
    variant: str = "nominal"


def studies(a: argparse.Namespace) -> list[Study]:
    R, T, SR, ST, DR, DT = a.reps, a.trials, a.sweep_reps, a.sweep_trials, a.div_reps, a.div_trials
    norm_td = {"normalise": "true", "alpha_a": "0.02", "lam": "0.8", "eta_c": "0.95"}
    unnorm = {"normalise": "false"}
    out = [
        Study("vac", "vac-lstd", T, R, {"record_gradients": "true"}, save_agents=True),
        Study("nac", "nac-lstd", T, R, save_agents=True),
        Study("vgbp-lstd", "vgbp-lstd", T, R, save_agents=True),
        Study("sac-td", "sac", T, R, {"critic": "td"}, save_agents=True),
        Study("sac-lstd", "sac", T, R, {"critic": "lstd"}, save_agents=True),
        Study("vac-td", "vac-td", T, R, save_agents=True),
        Study("nac-td", "nac-td", T, R, save_agents=True),
        Study("nac-td-norm", "nac-td", T, R, norm_td, save_agents=True),
        Study("gradients", "vac-lstd", 1, a.gradient_seeds,
              {"actor_updates": "false", "record_gradients": "true"}, save_agents=True),
        Study("nac-unnorm-a1e-6", "nac-lstd", DT, DR, {**unnorm, "alpha_a": "1e-6"}),
        Study("nac-unnorm-a0.3", "nac-lstd", DT, DR, {**unnorm, "alpha_a": "0.3"}),
        Study("nac-unnorm-etac0", "nac-lstd", DT, DR, {**unnorm, "alpha_a": "0.3", "eta_c": "0"}),
        Study("nac-td-etac0.5", "nac-td", DT, DR, {"eta_c": "0.5"}, save_agents=True),
        Study("nac-td-etac0.95", "nac-td", DT, DR, {"eta_c": "0.95"}, save_agents=True),
    ]  # fmt: skip
    out += [
        Study("vac-setup", "vac-lstd", T, R, variant="setup", save_agents=True),
        Study("nac-setup", "nac-lstd", T, R, variant="setup"),
        # C8.3-C8.5: VGBP-LSTD on the same twin with its learned model as the predictor
        # of the delayed state, as the thesis ran it on its setup (6-7-1)
        Study(
            "vgbp-setup",
            "vgbp-lstd",
            T,
            R,
            {"predictor": "model"},
            save_agents=True,
            variant="setup",
        ),
    ]
    table_4_3 = {"0": ("0.6", "0.99", "0.2"), "0.999": ("0.6", "0.99", "0.1"),
                 "1": ("0.8", "0.90", "0.2")}  # fmt: skip
    if a.full:
        table_4_3 |= {"0.5": ("0.6", "0.99", "0.3"), "0.95": ("0.8", "0.99", "0.2")}
    for eta, (lam, eta_c, alpha) in table_4_3.items():
        over = {"eta_F": eta, "lam": lam, "eta_c": eta_c, "alpha_a": alpha}
        out.append(Study(f"vac-etaF{eta}", "vac-lstd", ST, SR, over))
    return out


def study_run(s: Study, root: Path) -> Run:
    """The lrsel run (configuration and folder ``root/NAME``) of study ``s``."""
    spec = load_spec(PEND)
    params = agent_class(s.agent).resolve_params(spec, s.overrides)
    config = RunConfig(PEND, s.agent, params, s.variant, s.trials, s.reps, seed=0)
    return Run(config, root / s.name, "learn-save-agent" if s.save_agents else "learn")


def run_study(s: Study, root: Path, workers: int) -> dict:
    run = study_run(s, root)
    print(f"== {s.name}: {s.reps} x {s.trials} trials", flush=True)
    outcome = JobRunner(workers, progress=False, desc=s.name).run(
        [Job(run, rep) for rep in range(s.reps)]
    )
    if outcome.failures:
        print(f"   {len(outcome.failures)} failed repetitions", flush=True)
    return write_summary(run)


# -- chapter 8-1: the one-at-a-time VAC sweep (C8.6-C8.11) --------------------------------
SWEEP_NAME = "vac-sweep"
VAC_SWEEP = {
    "q": ("0.0001", "0.001", "0.01"),  # C8.6: the thesis' interval [1e-4, 1e-2]
    "lam": ("0.6", "0.8", "0.85"),  # C8.7: [0.6, 0.85]; 0.8 is Table 4-3's other λ
    "eta_c": ("0.9", "0.95", "0.99", "1"),  # C8.8
    "policy_init": ("zero", "uniform"),  # C8.9: random ϑ₀
    "angle_eps_deg": ("1", "5"),  # C8.10
    "alpha_a": ("0.1", "0.2", "0.3", "0.9"),  # C8.11: Table 4-3's 0.1-0.3, and ×3 (×1/3 = 0.1)
    "eta_F": ("0.5", "0.9", "0.99"),  # C4.11 (below 0.9) and C8.11 (η_F among the five)
}
"""The swept values; every other parameter keeps the task file's tuned value (the base
point: q = 1e-3, λ = 0.6, η_c = 0.99, ϑ₀ = 0, ε_angle = 1°, α_a = 0.3, η_F = 0.9)."""
TUNING_KEYS = ("alpha_a", "lam", "eta_c", "eta_F", "q")  # the parameters C8.11 compares


def vac_sweep(reps: int, trials: int) -> Sweep:
    return Sweep(PEND, ("vac-lstd",), grid=VAC_SWEEP, design="one-at-a-time", reps=reps,
                 trials=trials, seed=0)  # fmt: skip


def run_vac_sweep(reps: int, trials: int, root: Path, workers: int) -> None:
    """Run (or continue: finished repetitions are kept) the VAC sweep in ``root/vac-sweep``."""
    sweep = vac_sweep(reps, trials)
    print(f"== {SWEEP_NAME}: one-at-a-time over {', '.join(sweep.keys)}, {reps} x {trials}",
          flush=True)  # fmt: skip
    result = run_sweep(sweep, root / SWEEP_NAME, workers=workers, progress=False)
    if result.failures:
        print(f"   {len(result.failures)} failed repetitions", flush=True)


def sweep_series(root: Path) -> dict[str, dict[str, dict]] | None:
    """Per swept key, its values (as text) → the point's metrics (``measure_folder``); the
    base point belongs to every key's series. ``None`` without a sweep record."""
    path = root / SWEEP_NAME / "sweep.json"
    if not path.is_file():
        return None
    record = json.loads(path.read_text())
    points = record["points"]
    base = points[0]["values"]  # one-at-a-time: the base point comes first (lrsel.sweep)
    measured = {
        p["folder"]: measure_folder(root / SWEEP_NAME / p["folder"], fingerprint=p["fingerprint"])
        for p in points
    }
    out: dict[str, dict[str, dict]] = {}
    for key in record["keys"]:
        for p in points:
            varied = [k for k, v in p["values"].items() if v != base[k]]
            if varied in ([], [key]) and measured[p["folder"]] is not None:
                out.setdefault(key, {})[p["values"][key]] = measured[p["folder"]]
    return out


def overlap(cis: list[tuple[float, float, float]]) -> bool | None:
    """Whether 95 % CIs (mean, low, high) overlap pairwise (for intervals: all share a
    point); ``None`` if fewer than two or any is undefined (one repetition)."""
    if len(cis) < 2 or any(not (math.isfinite(c[1]) and math.isfinite(c[2])) for c in cis):
        return None
    return max(c[1] for c in cis) <= min(c[2] for c in cis)


def interval_verdict(series: dict[str, dict], lo: float, hi: float) -> tuple[str, str]:
    """C8.6, C8.7 (THESIS-AC §10): the M1 and M2 CIs of the points inside [lo, hi] overlap.
    Points outside are reported (do they degrade: M2 below every inside CI). Returns
    (measured, verdict)."""
    inside = {v: r for v, r in series.items() if lo <= float(v) <= hi}
    outside = {v: r for v, r in series.items() if v not in inside}
    m2 = overlap([r["final"] for r in inside.values()])
    m1_ = overlap([r["m1_ci"] for r in inside.values()])
    text = "; ".join(
        f"{v}: M2 {fmt_ci(r['final'])}, M1 {fmt_ci(r['m1_ci'])}" for v, r in
        sorted(series.items(), key=lambda kv: float(kv[0]))
    )  # fmt: skip
    if outside and inside:
        floor = min(r["final"][1] for r in inside.values())
        worse = [v for v, r in outside.items() if r["final"][0] < floor]
        text += f"; outside [{lo:g}, {hi:g}] below every inside CI: {worse or 'none'}"
    if m2 is None or m1_ is None:
        return text, "not measurable: needs ≥ 2 points in the interval with ≥ 2 repetitions"
    if m2 and m1_:
        return text, "reproduced (M1 and M2 CIs inside the interval overlap)"
    return text, "differs (" + ("M2" if not m2 else "M1") + " CIs inside the interval apart)"


def best_value(series: dict[str, dict]) -> str:
    return max(series, key=lambda v: series[v]["final"][0])


def eta_c_verdict(series: dict[str, dict], lo: float = 0.9, hi: float = 0.99) -> tuple[str, str]:
    """C8.8 (§10): M2 is maximal inside [lo, hi] and the M2 CIs within it overlap."""
    text, _ = interval_verdict(series, lo, hi)
    inside = [r["final"] for v, r in series.items() if lo <= float(v) <= hi]
    ov = overlap(inside)
    best = best_value(series)
    text += f"; best M2 at η_c = {best}"
    if ov is None:
        return text, "not measurable: needs ≥ 2 points in [0.9, 0.99] with ≥ 2 repetitions"
    if ov and lo <= float(best) <= hi:
        return text, "reproduced (best inside [0.9, 0.99], its CIs overlap)"
    if ov:
        return text, (f"partly: variation inside [0.9, 0.99] slight (CIs overlap) but the best "
                      f"is η_c = {best}")  # fmt: skip
    return text, "differs (M2 CIs inside [0.9, 0.99] apart)"


def random_init_verdict(zero: dict, uniform: dict) -> tuple[str, str]:
    """C8.9 (§10): the M2 CIs of ϑ₀ = 0 and random ϑ₀ overlap, and the across-repetition
    std of the return over trials 1-50 (mean over those trials) is larger for random ϑ₀."""
    text = (f"M2 ϑ₀ = 0 {fmt_ci(zero['final'])}, random {fmt_ci(uniform['final'])}; std "
            f"across repetitions over trials 1–{min(50, zero['trials'])} "
            f"{zero['early_std']:.0f} vs {uniform['early_std']:.0f}")  # fmt: skip
    ov = overlap([zero["final"], uniform["final"]])
    if ov is None or not math.isfinite(zero["early_std"] + uniform["early_std"]):
        return text, "not measurable: needs ≥ 2 repetitions"
    more = uniform["early_std"] > zero["early_std"]
    if ov and more:
        return text, "reproduced (performs as well, CIs overlap; higher early variance)"
    if ov:
        return text, "partly: performs as well (CIs overlap) but the variance is not higher"
    return text, "differs (M2 CIs apart)"


def angle_verdict(series: dict[str, dict], claim: str = "1") -> tuple[str, str]:
    """C8.10 (§10): the M2 of ε_angle = ``claim`` lies within the 95 % CI of the best."""
    text = "; ".join(
        f"{v}°: M2 {fmt_ci(r['final'])}, M1 {fmt_ci(r['m1_ci'])}, M7 "
        f"{np.mean(r['updates_per_trial']) if 'updates_per_trial' in r else math.nan:.1f}"
        for v, r in sorted(series.items(), key=lambda kv: float(kv[0]))
    )
    keys = {float(v): v for v in series}
    if float(claim) not in keys or len(series) < 2:
        return text, f"not measurable: ε_angle = {claim}° and another value needed"
    best = series[best_value(series)]["final"]
    mine = series[keys[float(claim)]]["final"][0]
    if not math.isfinite(best[1]):
        return text, "not measurable: needs ≥ 2 repetitions"
    if mine >= best[1]:
        return text, f"reproduced ({claim}° within the CI of the best)"
    return text, f"differs ({claim}° below the CI of the best)"


def most_tuning_verdict(by_key: dict[str, dict[str, dict]], claim: str = "alpha_a"
                        ) -> tuple[str, str]:  # fmt: skip
    """C8.11 (§10): the largest M2 degradation over a parameter's swept range (best mean M2
    − worst mean M2) is ``claim``'s; the M1 range is reported beside it. Reproduced when it
    is the largest and its best and worst M2 CIs are apart."""
    loss, spread = {}, {}
    for key, series in by_key.items():
        if len(series) < 2:
            continue
        m2s = {v: r["final"] for v, r in series.items()}
        hi, lo = max(m2s, key=lambda v: m2s[v][0]), min(m2s, key=lambda v: m2s[v][0])
        loss[key] = (m2s[hi][0] - m2s[lo][0], m2s[hi], m2s[lo])
        m1s = [r["t90"] for r in series.values()]
        spread[key] = max(m1s) - min(m1s)
    text = "; ".join(f"{SYMBOL.get(k, k)}: M2 loss {v[0]:.0f}, M1 range {spread[k]} trials"
                     for k, v in sorted(loss.items(), key=lambda kv: -kv[1][0]))  # fmt: skip
    if claim not in loss or len(loss) < 2:
        return text, "not measurable: the sweep has not run"
    top = max(loss, key=lambda k: loss[k][0])
    if top != claim:
        return text, f"differs (largest for {SYMBOL.get(top, top)})"
    _, best, worst = loss[claim]
    apart = math.isfinite(best[1]) and worst[2] < best[1]
    return text, "reproduced" + (" (best and worst CIs apart)" if apart else
                                 ", a tendency (best and worst CIs overlap)")  # fmt: skip


def c41_verdict(first: np.ndarray, claim: float = 6.0) -> str:
    """C4.1 (§10: "≈N trials" matches within ±50 % of N; a "reproduced" needs N inside the
    95 % CI): the median M3 within [N/2, 3N/2], and whether N lies in the median's CI."""
    med, lo, hi = median_ci(first)
    if not 0.5 * claim <= med <= 1.5 * claim:
        return f"differs (median {med:g}, outside {0.5 * claim:g}..{1.5 * claim:g})"
    if math.isnan(lo):
        return "reproduced (within ±50 %; too few repetitions for a CI of the median)"
    if lo <= claim <= hi:
        return "reproduced (within ±50 %, and 6 inside the CI of the median)"
    return "reproduced within ±50 % (6 outside the CI of the median)"


def _sort_key(value: str) -> tuple[int, float | str]:
    try:
        return 0, float(value)
    except ValueError:
        return 1, value


SYMBOL = {"alpha_a": "α_a", "lam": "λ", "eta_c": "η_c", "q": "q", "eta_F": "η_F",
          "angle_eps_deg": "ε_angle", "policy_init": "ϑ₀"}  # fmt: skip


# -- metrics (THESIS-AC 0.6) ------------------------------------------------------------
def t_ci(x: np.ndarray) -> tuple[float, float, float]:
    x = np.asarray(x, dtype=float)
    m = float(x.mean())
    if len(x) < 2:
        return m, math.nan, math.nan
    h = float(stats.t.ppf(0.975, len(x) - 1) * x.std(ddof=1) / math.sqrt(len(x)))
    return m, m - h, m + h


def m1(curve: np.ndarray) -> tuple[int, int]:
    """(90 % time, 95 % band time) in trials (1-based) of a mean curve."""
    tail = max(1, int(round(0.1 * len(curve))))
    final, first = curve[-tail:].mean(), curve[0]
    reached = curve >= first + 0.9 * (final - first)
    t90 = int(np.argmax(reached)) + 1 if reached.any() else len(curve)
    outside = np.abs(curve - final) > 0.05 * abs(final - first)
    band = int(np.nonzero(outside)[0].max()) + 2 if outside.any() else 1
    return t90, min(band, len(curve))


def per_rep_m1(ret: np.ndarray) -> np.ndarray:
    return np.array([m1(r)[0] for r in ret], dtype=float)


def m4(success: np.ndarray, hold: int = 5) -> np.ndarray:
    """Per repetition, the first trial (1-based) from which success holds ``hold`` trials."""
    out = []
    for row in success:
        run = np.convolve(row, np.ones(hold), "valid") >= hold
        out.append(int(np.argmax(run)) + 1 if run.any() else np.nan)
    return np.array(out, dtype=float)


def m6(ret: np.ndarray, failed: int, diverged: np.ndarray | None = None) -> float:
    """Fraction of repetitions that diverged: the CSV's ``diverged`` column (M6 as
    lrsel.experiment records it: ϑ non-finite or beyond 10³, or 10 trials below the
    zero-action return after trial 50) when the files have it, or 10 consecutive trials
    below the zero-action return after the first quarter of the trials (for studies
    shorter than the thesis' 200), 10 identical returns in a row (a saturated, runaway
    policy), or a repetition that failed (a non-finite value)."""
    start = max(1, ret.shape[1] // 4)
    below = ret[:, start:] < ZERO_RETURN
    # the same return to 1e-9 in 10 trials in a row: every action is clipped, so exploration
    # has no effect any more; ϑ has run away (M6's ‖ϑ‖ > 10³ without the saved agents)
    frozen = np.abs(np.diff(ret, axis=1)) < 1e-9
    k = min(10, below.shape[1])
    div = [
        bool(k and (np.convolve(b, np.ones(k), "valid") >= k).any())
        or (f.size >= 9 and bool((np.convolve(f, np.ones(9), "valid") >= 9).any()))
        for b, f in zip(below, frozen, strict=True)
    ]
    if diverged is not None:
        div = [d or bool(np.nan_to_num(c)[-1] > 0) for d, c in zip(div, diverged, strict=True)]
    return (sum(div) + failed) / (len(div) + failed) if len(div) + failed else math.nan


def greedy_rollout(agent: Agent, seed: int = 0, variant: str = "nominal") -> np.ndarray:
    """True states s(1..T) of one greedy trial on ``variant`` (the agent acts on what the
    variant's sensors give it)."""
    env = lrsel.load(PEND, variant, seed=seed)
    agent.greedy = True
    ts = env.reset()
    s, states = ts.observation["state"], []
    agent.begin_trial(s)
    while not ts.last():
        ts = env.step(agent.act(s))
        s = ts.observation["state"]
        states.append(env.task.last_state.copy())
    return np.array(states)


def swings(states: np.ndarray) -> tuple[float, float]:
    """M5 (1 + reversals of ω beyond ±0.5 rad/s before |θ| < 0.3) and the time (s) of the
    first |θ| < 0.3; NaN swings if the top is never reached."""
    theta, omega = states[:, 0], states[:, 1]
    top = np.nonzero(np.abs(theta) < 0.3)[0]
    if not top.size:
        return math.nan, math.nan
    sign, rev = 0, 0
    for w in omega[: top[0]]:
        s = 1 if w > 0.5 else -1 if w < -0.5 else 0
        if s and sign and s != sign:
            rev += 1
        sign = s or sign
    return 1.0 + rev, (top[0] + 1) * PERIOD


def angle_spread(G: np.ndarray) -> tuple[float, float]:
    """M8: std (degrees) of each estimate's angle to the mean direction; std of all pairwise
    angles."""
    U = G / np.linalg.norm(G, axis=1, keepdims=True)
    g = U.mean(axis=0)
    g /= np.linalg.norm(g)
    to_mean = np.degrees(np.arccos(np.clip(U @ g, -1, 1)))
    C = np.clip(U @ U.T, -1, 1)
    iu = np.triu_indices(len(U), 1)
    pair = np.degrees(np.arccos(C[iu]))
    return float(to_mean.std(ddof=1)), float(pair.std(ddof=1))


def load_agents(folder: Path, reps: list[int] | None = None) -> list[Agent]:
    """The saved agents of the finished repetitions ``reps`` (default: of all of them)."""
    if reps is None:
        reps = finished_reps(folder)[0]
    return [Agent.load(p) for r in reps if (p := folder / f"rep-{r:03d}.agent").is_file()]


def finished_reps(folder: Path, fingerprint: str | None = None) -> tuple[list[int], int, int]:
    """(finished repetitions, trials, failed repetitions) of a run folder, counted from its
    files: a repetition is finished when its ``rep-RRR.json`` carries the fingerprint of the
    folder's ``run.json``, its CSV has every trial's row and (for a run that keeps its
    agents) its ``.agent`` file exists; failed when it is not finished and its
    ``.failed.json`` carries that fingerprint. ``([], 0, 0)`` without a ``run.json``, or
    when its fingerprint is not ``fingerprint`` (the folder holds another configuration,
    or the results of an older format)."""
    try:
        record = json.loads((folder / "run.json").read_text())
        fp, conf = record["fingerprint"], record["configuration"]
        trials, keep = int(conf["trials"]), conf.get("kind") == "learn-save-agent"
    except (OSError, ValueError, KeyError, TypeError):
        return [], 0, 0
    if fingerprint is not None and fp != fingerprint:
        return [], 0, 0
    done, failed = [], 0
    for path in sorted(folder.glob("rep-[0-9][0-9][0-9].json")):
        rep = int(path.stem[4:])
        try:
            ok = json.loads(path.read_text()).get("fingerprint") == fp
            with open(path.with_suffix(".csv")) as f:
                ok = ok and sum(1 for _ in f) - 1 == trials
        except (OSError, ValueError, AttributeError):
            ok = False
        if ok and (not keep or path.with_suffix(".agent").is_file()):
            done.append(rep)
    for path in folder.glob("rep-[0-9][0-9][0-9].failed.json"):
        rep = int(path.name[4:7])
        try:
            mine = json.loads(path.read_text()).get("fingerprint") == fp
        except (OSError, ValueError, AttributeError):
            mine = False
        failed += int(mine and rep not in done)
    return done, trials, failed


def median_ci(x: np.ndarray, level: float = 0.95) -> tuple[float, float, float]:
    """Median and its distribution-free ``level`` CI from the order statistics (the
    binomial(n, 1/2) interval; NaN ends where n is too small). NaN entries (a repetition
    that never reached the top) count as larger than every finite value."""
    x = np.sort(np.where(np.isfinite(x), x, np.inf))
    n = len(x)
    if not n:
        return math.nan, math.nan, math.nan
    med = float(np.median(x))
    lo_k = int(stats.binom.ppf((1 - level) / 2, n, 0.5))  # lower order statistic (1-based)
    hi_k = n - lo_k + 1
    if lo_k < 1 or hi_k > n:
        return med, math.nan, math.nan
    return med, float(x[lo_k - 1]), float(x[hi_k - 1])


def measure_folder(
    folder: Path, save_agents: bool = False, fingerprint: str | None = None
) -> dict | None:
    """Every metric of one run folder over its finished repetitions (``None`` if none, or
    if the folder holds another configuration than ``fingerprint``)."""
    done, trials, failed = finished_reps(folder, fingerprint)
    if not done:
        return None
    reps = read_repetitions(folder, done, trials)
    ret, succ = reps["return"], reps["success"]
    tail = max(1, int(round(0.1 * ret.shape[1])))
    t90, band = m1(ret.mean(axis=0))
    early = ret[:, : min(50, ret.shape[1])]
    out = {
        "n": ret.shape[0], "reps": done, "trials": ret.shape[1], "ret": ret, "success": succ,
        "final": t_ci(ret[:, -tail:].mean(axis=1)), "t90": t90, "band": band,
        "m1_reps": per_rep_m1(ret), "m4": m4(succ),
        "success_final": float(succ[:, -tail:].mean()),
        "m6": m6(ret, failed, reps.get("diverged")), "failed": failed,
        "early_std": float(early.std(axis=0, ddof=1).mean()) if len(ret) > 1 else math.nan,
        "first_top": first_trial_with(reps["reached_top"]) if "reached_top" in reps else None,
        "swings_tail": reps["swings"][:, -tail:] if "swings" in reps else None,
        "updates_col": reps["actor_updates"] if "actor_updates" in reps else None,
    }  # fmt: skip
    out["m1_ci"] = t_ci(out["m1_reps"])
    agents = load_agents(folder, done) if save_agents else []
    if agents:
        out["updates_per_trial"] = np.array([a.actor_updates / trials for a in agents])
    elif out["updates_col"] is not None:
        out["updates_per_trial"] = out["updates_col"].mean(axis=1)
    return out


def measure(root: Path, s: Study) -> dict | None:
    out = measure_folder(root / s.name, s.save_agents, study_run(s, root).fingerprint)
    if out is not None:
        out["name"] = s.name
    return out


def greedy_metrics(
    root: Path, name: str, variant: str = "nominal", reps: list[int] | None = None
) -> dict | None:
    """M5 and the rest of the greedy rollouts (on ``variant``) of the saved agents of
    repetitions ``reps``."""
    agents = load_agents(root / name, reps)
    if not agents:
        return None
    sw, t_top, rest = [], [], []
    mu_at, frac_big = [], []
    axes = [np.linspace(-np.pi, np.pi, 100), np.linspace(-25, 25, 100)]
    for i, agent in enumerate(agents):
        states = greedy_rollout(agent, seed=i, variant=variant)
        n, t = swings(states)
        sw.append(n)
        t_top.append(t)
        last = states[-int(0.5 / PERIOD) :]
        rest.append((np.abs(last[:, 0]).mean(), np.abs(last[:, 1]).mean()))
        if hasattr(agent, "policy"):
            mu_at.append(float(agent.policy.mean(np.array([-np.pi, 4.0]))[0]))
            frac_big.append(float((np.abs(agent.policy.mean_on_grid(axes)) > 3).mean()))
    return {"swings": np.array(sw), "t_top": np.array(t_top), "rest": np.array(rest),
            "mu_at": np.array(mu_at), "frac_big": np.array(frac_big)}  # fmt: skip


def gradient_metrics(root: Path, reps: list[int] | None = None) -> dict | None:
    agents = load_agents(root / "gradients", reps)
    if len(agents) < 6:
        return None
    logs = [a.gradients.arrays() for a in agents]
    end_w = np.array([g["w"][g["updated"] == -1][-1] for g in logs])
    end_fw = np.array([g["Fw"][g["updated"] == -1][-1] for g in logs])
    within = logs[0]
    tested = within["updated"] >= 0
    return {
        "n": len(agents),
        "seeds6": (angle_spread(end_w[:6]), angle_spread(end_fw[:6])),
        "seedsall": (angle_spread(end_w), angle_spread(end_fw)),
        "within": (angle_spread(within["w"][tested]), angle_spread(within["Fw"][tested]))
        if tested.sum() > 2
        else None,
    }


# -- the document -----------------------------------------------------------------------
def fmt_ci(c: tuple[float, float, float], digits: int = 0) -> str:
    m, lo, hi = c
    if math.isnan(lo):
        return f"{m:.{digits}f}"
    return f"{m:.{digits}f} ({lo:.{digits}f} .. {hi:.{digits}f})"


def welch(a: np.ndarray, b: np.ndarray) -> float:
    a, b = a[np.isfinite(a)], b[np.isfinite(b)]
    if len(a) < 2 or len(b) < 2:
        return math.nan
    return float(stats.ttest_ind(a, b, equal_var=False).pvalue)


def median_iqr(x: np.ndarray) -> str:
    x = x[np.isfinite(x)]
    if not x.size:
        return "never"
    q1, q2, q3 = np.percentile(x, [25, 50, 75])
    return f"{q2:g} (IQR {q1:g}..{q3:g}; {x.size} reps)"


def better(a: dict, b: dict) -> str:
    """Verdict for "a beats b" on the final return: reproduced with non-overlapping 95 %
    CIs, a tendency when they overlap, differs otherwise."""
    if a["final"][0] <= b["final"][0]:
        apart = a["final"][2] < b["final"][1]
        return "differs (reversed" + (", CIs apart)" if apart else ", but the CIs overlap)")
    if a["final"][1] > b["final"][2]:
        return "reproduced"
    return "tendency only (CIs overlap)"


def claims(
    m: dict, g: dict, gv: dict | None, grad: dict | None, cmd: str, sweep: dict | None = None
) -> list[tuple]:
    rows: list[tuple] = []
    NM = "not measurable"

    def row(cid, claim, thesis, measured, verdict, study=""):
        how = f"`{cmd}` → `{study}`" if study else "—"
        rows.append((cid, claim, thesis, measured, verdict, how))

    v, n = m.get("vac"), m.get("nac")
    gvac = g.get("vac")
    if v:
        if v["first_top"] is not None and np.isfinite(v["first_top"]).any():
            med, lo, hi = median_ci(v["first_top"])
            ci = "" if math.isnan(lo) else f"; 95 % CI of the median {lo:.0f}..{hi:.0f}"
            row(
                "C4.1",
                "VAC first reaches the top after ≈6 trials",
                "≈6",
                "M3, first trial with |θ| < 0.1 at any step (`reached_top`): "
                + median_iqr(v["first_top"])
                + ci,
                c41_verdict(v["first_top"]),
                "vac",
            )
        elif v["first_top"] is not None:
            row(
                "C4.1",
                "VAC first reaches the top after ≈6 trials",
                "≈6",
                f"no repetition reached the top in {v['trials']} trials",
                "differs",
                "vac",
            )
        else:
            first_success = first_trial_with(v["success"])
            row(
                "C4.1",
                "VAC first reaches the top after ≈6 trials",
                "≈6",
                "proxy (these files have no `reached_top` column), first trial with the "
                "success flag (|θ| < 0.1 over the last 0.5 s, stricter than M3): "
                + median_iqr(first_success),
                "not measurable here (needs the per-trial reached_top column); proxy shown",
                "vac",
            )
        c = v["ret"].mean(axis=0)
        drop = [t + 1 for t in range(5, min(12, len(c) - 1)) if c[t + 1] < c[t]]
        row(
            "C4.2",
            "a kink after the first top (overshoot, swinging around)",
            "trials 6–12",
            f"mean curve drops after trials {drop or 'none'} (no CI test: {v['n']} reps)",
            "reproduced (qualitative)" if drop else "differs",
            "vac",
        )
        row("C4.3", "VAC has a steady swing-up from ≈17 trials", "≈17",
            "M4 " + median_iqr(v["m4"]),
            "reproduced" if np.isfinite(v["m4"]).any() and 8.5 <= np.nanmedian(v["m4"]) <= 25.5
            else "differs", "vac")  # fmt: skip
        row(
            "C4.4",
            "VAC converges after 40 trials (2 min)",
            "40 trials",
            f"M1: 90 % after {v['t90']} trials, 95 % band after {v['band']} trials",
            "reproduced" if 20 <= v["t90"] <= 60 or 20 <= v["band"] <= 60 else "differs",
            "vac",
        )
    if gvac:
        t = gvac["t_top"]
        rest = gvac["rest"]
        row(
            "C4.5",
            "greedy swing-up takes ≈1 s, then rests at a slight angle",
            "≈1 s",
            f"first |θ| < 0.3 after {np.nanmedian(t):.2f} s (median of {len(t)}); last 0.5 s:"
            f" mean |θ| {rest[:, 0].mean():.3f} rad, |ω| {rest[:, 1].mean():.3f} rad/s",
            "reproduced" if 0.5 <= np.nanmedian(t) <= 1.5 else "differs",
            "vac",
        )
        mu = gvac["mu_at"]
        row(
            "C4.7",
            "the desired action exceeds the bounds, e.g. at [−π, 4]",
            "|μ| > 3",
            f"|μ([−π, 4])| > 3 in {int((np.abs(mu) > 3).sum())}/{len(mu)} reps (values "
            f"{np.round(mu, 1).tolist()}); |μ| > 3 on {100 * gvac['frac_big'].mean():.0f} % "
            "of the grid",
            "reproduced" if (np.abs(mu) > 3).mean() > 0.5 else "differs",
            "vac",
        )
        sw = gvac["swings"]
        two = float(np.mean(sw == 2))
        row(
            "C4.8",
            "VAC needs only two swings, always",
            "2 swings",
            f"greedy swings {np.unique(sw[np.isfinite(sw)], return_counts=True)[0].tolist()}"
            f" with counts {np.unique(sw[np.isfinite(sw)], return_counts=True)[1].tolist()};"
            f" {100 * two:.0f} % two",
            "reproduced" if two >= 0.9 else "differs",
            "vac",
        )
    if v:
        tail = max(1, v["trials"] // 10)
        lastfail = 1 - v["success_final"]
        greedy_fail = float(np.mean(~np.isfinite(gvac["t_top"]))) if gvac else math.nan
        row(
            "C4.6",
            "min-bound spikes are exploration-induced failed swing-ups",
            "qualitative",
            f"exploring failure rate (no success) over the last {tail} trials "
            f"{100 * lastfail:.0f} %; greedy rollouts never reaching the top "
            f"{100 * greedy_fail:.0f} %",
            "reproduced" if lastfail > greedy_fail else "differs",
            "vac",
        )
    if v and "updates_per_trial" in v:
        u = v["updates_per_trial"]
        row(
            "C4.9",
            "w converges in ≈2–5 steps; 20–50 actor updates per trial",
            "20–50",
            f"{u.mean():.1f} updates per trial (reps {u.min():.1f}..{u.max():.1f}); "
            f"{100 / max(u.mean(), 1e-9):.1f} steps per update on average",
            "reproduced" if 20 <= u.mean() <= 50 else "differs",
            "vac",
        )
    eta = {k: m.get(f"vac-etaF{k}") for k in ("0", "0.999", "1")}
    if v and all(eta.values()):
        fast = max(v["t90"], eta["0"]["t90"])
        slow = min(eta["0.999"]["t90"], eta["1"]["t90"])
        row(
            "C4.10",
            "η_F ≤ 0.95 learns fastest (Table 4-3 parameters)",
            "ordering",
            "M1 (90 %, trials): "
            + ", ".join(f"η_F={k}: {e['t90']}" for k, e in eta.items())
            + f", η_F=0.9: {v['t90']} (only the first {eta['0']['trials']} trials of the sweep"
            " studies)",
            "reproduced" if fast < slow else "differs",
            "vac-etaF*",
        )
        if not (sweep and len(sweep.get("eta_F", {})) >= 2):
            row(
                "C4.11",
                "η_F has a modest influence below 0.9",
                "qualitative",
                f"final return η_F=0: {fmt_ci(eta['0']['final'])}, η_F=0.9: "
                f"{fmt_ci(v['final'])} (other parameters differ: Table 4-3)",
                "not measured: the VAC sweep (η_F alone varied) has not run; see C4.10",
                "vac-etaF0",
            )
    if sweep and len(sweep.get("eta_F", {})) >= 2:
        measured, judged = interval_verdict(sweep["eta_F"], 0.0, 0.9)
        row("C4.11", "η_F has a modest influence below 0.9 (8-1)", "qualitative",
            measured + " (η_F alone varied)", judged, SWEEP_NAME)  # fmt: skip
    vs, ns = m.get("vac-setup"), m.get("nac-setup")
    if v and vs:
        ratio = vs["t90"] / v["t90"]
        row(
            "C4.12",
            "VAC on the setup needs ≈3 min; simulation learns in a third of the time",
            "ratio ≈3",
            f"M1 setup {vs['t90']} trials ({vs['t90'] * 3 / 60:.1f} min) vs nominal "
            f"{v['t90']} ({v['t90'] * 3 / 60:.1f} min): ratio {ratio:.1f}; 95 % band "
            f"{vs['band']} vs {v['band']}",
            "reproduced" if 1.5 <= ratio <= 4.5 else "differs",
            "vac-setup, vac",
        )
        lower = vs["final"][2] < v["final"][1]
        row(
            "C4.13",
            "on the setup stabilisation spans trials 40–60, no dip, lower final return",
            "trials 40–60",
            f"final return setup {fmt_ci(vs['final'])} vs nominal {fmt_ci(v['final'])}; "
            "M4 setup " + median_iqr(vs["m4"]),
            "reproduced (lower final return, CIs apart)" if lower else "differs",
            "vac-setup, vac",
        )
    else:
        for cid, text in (
            ("C4.12", "VAC on the setup needs ≈3 min (a third in simulation)"),
            ("C4.13", "on the setup stabilisation spans trials 40–60"),
        ):
            row(cid, text, "setup", "—", NM + ": the setup study did not run")
    if n and ns:
        any_success = float(np.mean(ns["success"].any(axis=1)))
        third = max(2, ns["trials"] // 3)
        fl_s = float(np.mean(ns["ret"][:, -third:].std(axis=1, ddof=1)))
        fl_n = float(np.mean(n["ret"][:, -third:].std(axis=1, ddof=1)))
        row(
            "C4.23",
            "NAC on the setup fluctuates more; not every run finds a swing-up",
            "< all runs",
            f"{100 * any_success:.0f} % of setup runs ever hold the success flag; std of "
            f"returns over the last {third} trials {fl_s:.0f} (setup) vs {fl_n:.0f} (nominal)",
            "reproduced" if any_success < 1 and fl_s > fl_n else "differs",
            "nac-setup, nac",
        )
    if v and vs and n and ns:
        rv, rn = vs["t90"] / v["t90"], ns["t90"] / n["t90"]
        row(
            "C4.24",
            "NAC suffers more from the setup than VAC; VAC beats NAC there",
            "ordering",
            f"M1 ratio setup/nominal NAC {rn:.1f} vs VAC {rv:.1f}; final on the setup VAC "
            f"{fmt_ci(vs['final'])} vs NAC {fmt_ci(ns['final'])}",
            "reproduced" if rn > rv and vs["final"][0] > ns["final"][0] else "differs",
            "vac-setup, nac-setup",
        )
        worse = [x["final"][2] < y["final"][1] for x, y in ((vs, v), (ns, n))]
        row(
            "C4.25",
            "VAC and NAC are both much worse on the setup",
            "qualitative",
            f"final return VAC {fmt_ci(vs['final'])} vs {fmt_ci(v['final'])}; NAC "
            f"{fmt_ci(ns['final'])} vs {fmt_ci(n['final'])} (setup vs nominal)",
            "reproduced" if all(worse) else "differs",
            "vac-setup, nac-setup, vac, nac",
        )
    else:
        for cid, text in (
            ("C4.23", "NAC on the setup fluctuates; not every run swings up"),
            ("C4.24", "NAC suffers more from the setup than VAC"),
            ("C4.25", "VAC and NAC are both much worse on the setup"),
        ):
            row(cid, text, "setup", "—", NM + ": the setup studies did not run")
    d = {k: m.get(k) for k in ("nac-unnorm-a1e-6", "nac-unnorm-a0.3", "nac-unnorm-etac0")}
    if all(d.values()):
        row("C4.14", "unnormalised NAC diverges unless α_a ≈ 1e-6, which is very slow",
            "α_a ≈ 1e-6",
            f"M6 divergence α_a=0.3: {100 * d['nac-unnorm-a0.3']['m6']:.0f} %, α_a=1e-6: "
            f"{100 * d['nac-unnorm-a1e-6']['m6']:.0f} %; final return α_a=1e-6 "
            f"{fmt_ci(d['nac-unnorm-a1e-6']['final'])} (zero action {ZERO_RETURN})",
            "reproduced" if d["nac-unnorm-a0.3"]["m6"] > 0 and d["nac-unnorm-a1e-6"]["m6"] == 0
            else "differs", "nac-unnorm-a*")  # fmt: skip
        row(
            "C4.15",
            "NAC with η_c = 0 still diverges",
            "diverges",
            f"M6 {100 * d['nac-unnorm-etac0']['m6']:.0f} %; final return "
            f"{fmt_ci(d['nac-unnorm-etac0']['final'])}",
            "reproduced" if d["nac-unnorm-etac0"]["m6"] > 0 else "differs",
            "nac-unnorm-etac0",
        )
    td = {k: m.get(k) for k in ("nac-td", "nac-td-etac0.5", "nac-td-etac0.95")}
    if all(td.values()):
        row("C4.16", "unnormalised TD-NAC learns only with η_c = 0", "η_c = 0 works",
            "final return / M6: " + "; ".join(
                f"η_c={k.split('etac')[-1] if 'etac' in k else '0'}: {fmt_ci(e['final'])}"
                f" / {100 * e['m6']:.0f} %" for k, e in td.items()),
            "reproduced" if td["nac-td"]["m6"] == 0 and td["nac-td"]["final"][0] >
            max(td["nac-td-etac0.5"]["final"][0], td["nac-td-etac0.95"]["final"][0])
            else "differs", "nac-td*")  # fmt: skip
    if grad:
        (n6, v6), (na, va) = grad["seeds6"], grad["seedsall"]
        row("C4.17", "gradient spread at ϑ = 0: natural 13.3°, vanilla 2.7°", "13.3° / 2.7°",
            f"std of the angle to the mean direction (pairwise std): 6 seeds natural "
            f"{n6[0]:.1f}° ({n6[1]:.1f}°), vanilla {v6[0]:.1f}° ({v6[1]:.1f}°); {grad['n']} "
            f"seeds natural {na[0]:.1f}°, vanilla {va[0]:.1f}°"
            + (f"; within one trial natural {grad['within'][0][0]:.1f}°, vanilla "
               f"{grad['within'][1][0]:.1f}°" if grad["within"] else ""),
            "reproduced" if na[0] >= 3 * va[0] and 6.65 <= na[0] <= 26.6 and 1.35 <= va[0]
            <= 5.4 else ("ordering reproduced, values differ" if na[0] > va[0]
                         else "differs"), "gradients")  # fmt: skip
    nt, ntn = m.get("nac-td"), m.get("nac-td-norm")
    if nt and ntn and n:
        row("C4.18", "normalisation prevents divergence but slows learning", "qualitative",
            f"TD-NAC M1 normalised {ntn['t90']} vs unnormalised {nt['t90']} trials; M6 "
            f"{100 * ntn['m6']:.0f} % / {100 * nt['m6']:.0f} %; normalised NAC-LSTD M6 "
            f"{100 * n['m6']:.0f} %",
            ("no divergence either way; " + better(nt, ntn) + " that the normalised one is "
             "slower (return after the budget)") if ntn["m6"] == 0 and n["m6"] == 0
            else "differs", "nac-td, nac-td-norm, nac")  # fmt: skip
    vt = m.get("vac-td")
    if v and vt and n and ntn:
        p1 = welch(v["m1_reps"], vt["m1_reps"])
        p2 = welch(n["m1_reps"], ntn["m1_reps"])
        row(
            "C4.19",
            "LSTD critics learn faster than TD critics (VAC, normalised NAC)",
            "ordering",
            f"M1 VAC {v['t90']} vs TD-VAC {vt['t90']} (Welch p={p1:.2g} on per-rep M1); "
            f"NAC {n['t90']} vs normalised TD-NAC {ntn['t90']} (p={p2:.2g}); final VAC "
            f"{fmt_ci(v['final'])}, TD-VAC {fmt_ci(vt['final'])}, NAC {fmt_ci(n['final'])}, "
            f"normalised TD-NAC {fmt_ci(ntn['final'])}",
            f"VAC: {better(v, vt)}; NAC: {better(n, ntn)} (return after the budget; M1 "
            "misleads for curves that hardly rise)",
            "vac, vac-td, nac, nac-td-norm",
        )
    if vt and nt and ntn:
        row(
            "C4.20",
            "with a TD critic the natural gradient is better (TD-NAC > TD-VAC)",
            "ordering",
            f"final TD-NAC {fmt_ci(nt['final'])}, normalised TD-NAC {fmt_ci(ntn['final'])}, "
            f"TD-VAC {fmt_ci(vt['final'])}; M1 {nt['t90']}, {ntn['t90']}, {vt['t90']}",
            better(nt if nt["final"][0] >= ntn["final"][0] else ntn, vt),
            "nac-td, nac-td-norm, vac-td",
        )
    if v and n:
        p = welch(v["ret"][:, -max(1, v["trials"] // 10):].mean(1),
                  n["ret"][:, -max(1, n["trials"] // 10):].mean(1))  # fmt: skip
        row(
            "C4.21",
            "VAC outperforms NAC in simulation",
            "ordering",
            f"final VAC {fmt_ci(v['final'])} vs NAC {fmt_ci(n['final'])} (Welch p={p:.2g}); "
            f"M1 {v['t90']} vs {n['t90']} trials",
            "final return: "
            + better(v, n)
            + "; learning speed (M1): "
            + ("VAC faster" if v["t90"] < n["t90"] else "VAC not faster"),
            "vac, nac",
        )
    st, sl = m.get("sac-td"), m.get("sac-lstd")
    if st and sl:
        row("C4.22", "SAC learns faster with an LSTD critic than with TD", "ordering",
            f"M1 LSTD {sl['t90']} vs TD {st['t90']} trials "
            f"(p={welch(sl['m1_reps'], st['m1_reps']):.2g});"
            f" final LSTD {fmt_ci(sl['final'])}, TD {fmt_ci(st['final'])}",
            better(sl, st), "sac-td, sac-lstd")  # fmt: skip
    vg = m.get("vgbp-lstd")
    if v and vg:
        r4 = (
            np.nanmedian(v["m4"]) / np.nanmedian(vg["m4"])
            if (np.isfinite(v["m4"]).any() and np.isfinite(vg["m4"]).any())
            else math.nan
        )
        r1 = v["t90"] / vg["t90"]
        row("C8.1", "VAC and VGBP-LSTD converge at very similar speed", "ratio ≈ 1",
            f"M1 VAC {v['t90']} vs VGBP-LSTD {vg['t90']} trials (ratio {r1:.2f}); M4 ratio "
            f"{r4:.2f}",
            "reproduced" if (2 / 3 <= r4 <= 1.5) or (2 / 3 <= r1 <= 1.5) else "differs",
            "vac, vgbp-lstd")  # fmt: skip
    if gvac and gv and v and vg:
        tail_v = v["ret"][:, -max(1, v["trials"] // 10) :].ravel()
        tail_g = vg["ret"][:, -max(1, vg["trials"] // 10) :].ravel()
        lev = stats.levene(tail_v, tail_g).pvalue
        row("C8.2", "VAC always needs 2 swings, VGBP 2 or 3; VAC's final variance is smaller",
            "2 vs 2–3",
            f"greedy swings VAC {gvac['swings'].tolist()}, VGBP {gv['swings'].tolist()}; "
            f"variance of final returns VAC {tail_v.var():.3g} vs VGBP {tail_g.var():.3g} "
            f"(Levene p={lev:.2g})",
            "reproduced" if tail_v.var() < tail_g.var() and np.mean(gvac["swings"] == 2) >=
            0.9 else "differs", "vac, vgbp-lstd")  # fmt: skip
    vgs, vsg = m.get("vgbp-setup"), m.get("vac-setup")
    twins = "VAC on `setup` (delay present), VGBP-LSTD on `setup` with `predictor=model`"
    if vg and vgs:
        r = vgs["t90"] / vg["t90"]
        p = welch(vgs["m1_reps"], vg["m1_reps"])
        row("C8.3", "VGBP on the setup converges in 30 trials (1.5 min), as fast as in "
            "simulation", "30 trials; ratio ≈ 1",
            f"VGBP-LSTD on `setup` with `predictor=model`: M1 {vgs['t90']} trials (band "
            f"{vgs['band']}) vs nominal {vg['t90']} ({vg['band']}): ratio {r:.2f}; per-rep M1 "
            f"setup {fmt_ci(vgs['m1_ci'])} vs {fmt_ci(vg['m1_ci'])} (Welch p={p:.2g})",
            "reproduced" if 0.7 <= r <= 1.4 and (15 <= vgs["t90"] <= 45
                                                 or 15 <= vgs["band"] <= 45)
            else "ratio ≈ 1 reproduced, not the 30 trials" if 0.7 <= r <= 1.4
            else "differs", "vgbp-setup, vgbp-lstd")  # fmt: skip
    if vg and vgs and v and vsg:
        rv, rg = vsg["t90"] / v["t90"], vgs["t90"] / vg["t90"]
        pv, pg = welch(vsg["m1_reps"], v["m1_reps"]), welch(vgs["m1_reps"], vg["m1_reps"])
        slower_v = np.nanmean(vsg["m1_reps"]) > np.nanmean(v["m1_reps"]) and pv < 0.05
        slower_g = np.nanmean(vgs["m1_reps"]) > np.nanmean(vg["m1_reps"]) and pg < 0.05
        row("C8.4", "VAC's convergence is strongly affected by the setup, VGBP's is not",
            "ordering",
            f"M1 setup/nominal VAC {rv:.2f} (per-rep M1 Welch p={pv:.2g}), VGBP-LSTD {rg:.2f} "
            f"(p={pg:.2g}); final return setup/nominal VAC {fmt_ci(vsg['final'])} / "
            f"{fmt_ci(v['final'])}, VGBP {fmt_ci(vgs['final'])} / {fmt_ci(vg['final'])} "
            f"({twins})",
            "reproduced" if rv > rg and slower_v and not slower_g
            else "differs" + (" (VAC's M1 not significantly longer on the setup)"
                              if not slower_v else " (VGBP's M1 also longer)" if slower_g
                              else " (ratio ordering reversed)"),
            "vac-setup, vac, vgbp-setup, vgbp-lstd")  # fmt: skip
    if vgs and vsg:
        gvs, ggs = g.get("vac-setup"), g.get("vgbp-setup")

        def sw(r: dict, gr: dict | None) -> tuple[str, float]:
            if gr is not None:
                x = gr["swings"]
                return f"greedy {np.unique(x[np.isfinite(x)]).tolist()}", float(
                    np.median(np.where(np.isfinite(x), x, np.inf))
                )
            x = r["swings_tail"]
            if x is None:
                return "no swing counts", math.nan
            return "exploring, last 10 %", float(np.median(np.where(np.isfinite(x), x, np.inf)))

        (dv, mv), (dg, mg) = sw(vsg, gvs), sw(vgs, ggs)
        ov = overlap([vsg["final"], vgs["final"]])
        row("C8.5", "on the setup both final policies swing up in two swings, almost equal "
            "in quality", "2 swings; ≈ equal",
            f"median swings VAC {mv:g} ({dv}), VGBP {mg:g} ({dg}); M2 VAC "
            f"{fmt_ci(vsg['final'])}, VGBP {fmt_ci(vgs['final'])} ({twins})",
            "not measurable: needs ≥ 2 repetitions" if ov is None
            else "reproduced" if mv == 2 and mg == 2 and ov
            else "differs" + ("" if ov else " (M2 CIs apart)")
            + ("" if mv == mg == 2 else " (not two swings each)"),
            "vac-setup, vgbp-setup")  # fmt: skip
    if not (vg and vgs):
        for cid, text in (
            ("C8.3", "VGBP on the setup converges in 30 trials, like in simulation"),
            ("C8.4", "VAC is strongly affected by the setup, VGBP is not"),
        ):
            row(cid, text, "setup", "—", NM + ": the study `vgbp-setup` has not run")
    elif not (v and vsg):
        row("C8.4", "VAC is strongly affected by the setup, VGBP is not", "setup", "—",
            NM + ": the studies `vac` and `vac-setup` have not both run")  # fmt: skip
    if not (vgs and vsg):
        row(
            "C8.5",
            "on the setup both swing up in two swings, equal quality",
            "setup",
            "—",
            NM + ": the studies `vgbp-setup` and `vac-setup` have not both run",
        )
    sw_cmd = "vac-sweep"
    specs = (
        ("C8.6", "VAC: q ∈ [1e-4, 1e-2] has little influence", "interval", "q",
         lambda x: interval_verdict(x, 1e-4, 1e-2)),
        ("C8.7", "VAC: λ ∈ [0.6, 0.85] is safe, learning speed not heavily influenced",
         "interval", "lam", lambda x: interval_verdict(x, 0.6, 0.85)),
        ("C8.8", "VAC: η_c close to 1 is best; [0.90, 0.99] varies slightly", "interval",
         "eta_c", eta_c_verdict),
        ("C8.9", "VAC with random ϑ₀ also works, with higher variance", "qualitative",
         "policy_init",
         lambda x: random_init_verdict(x["zero"], x["uniform"]) if {"zero", "uniform"} <= set(x)
         else ("—", NM + ": a point is missing")),
        ("C8.10", "VAC: ε_angle = 1° works well", "1°", "angle_eps_deg", angle_verdict),
    )  # fmt: skip
    for cid, text, value, key, verdict in specs:
        if sweep and key in sweep and len(sweep[key]) >= 2:
            measured, judged = verdict(sweep[key])
            row(cid, text, value, measured, judged, sw_cmd)
        else:
            row(cid, text, value, "—", NM + ": the VAC sweep has not run", sw_cmd)
    if sweep:
        measured, judged = most_tuning_verdict({k: sweep[k] for k in TUNING_KEYS if k in sweep})
        row(
            "C8.11",
            "α_a is the VAC parameter that needs the most tuning",
            "qualitative",
            measured + " (over the swept values of each)",
            judged,
            sw_cmd,
        )
    else:
        row(
            "C8.11",
            "α_a is the VAC parameter that needs the most tuning",
            "qualitative",
            "—",
            NM + ": the VAC sweep has not run",
            sw_cmd,
        )
    row(
        "C8.12",
        "VAC's θ₀ has little influence: replaced at the first critic update",
        "property",
        "LSTD-Q has no θ₀ input (θ = A⁻¹b from A₀ = qI, b₀ = 0): the claim holds"
        " by construction; tests/test_critics.py::test_lstdq_equals_direct_least_squares_"
        "solution checks θ = A⁻¹b",
        "reproduced (by construction)",
    )
    rows.sort(key=lambda r: (r[0][:2], float(r[0][1:].split(".")[0]),
                             int(r[0].split(".")[1])))  # fmt: skip
    return rows


NOTES = [
    "- The thesis prints no return values (its figures are lost), so only timings, "
    "orderings and counts are compared; absolute returns are ours.",
    "- M1 depends on the horizon (final = mean of the last 10 % of the trials): a curve "
    "that still rises at the end of a shorter study looks converged earlier than it would "
    "over the thesis' 200 trials. The sweep's points (`--sweep-trials`) are compared with "
    "each other only.",
    "- M3 (C4.1) is the CSV's `reached_top` column: |θ| < 0.1 rad at any step of the "
    "trial (the thesis' 'reaches the top'); folders of older results without that "
    "column fall back to the first trial with the success flag, marked as a proxy.",
    "- The VAC sweep (C8.6–C8.11) is one-at-a-time around the task file's tuned values "
    "(`lrsel.sweep`, common random numbers: every point runs the same seeds), over q ∈ "
    "{1e-4, 1e-3, 1e-2}, λ ∈ {0.6, 0.8, 0.85}, η_c ∈ {0.9, 0.95, 0.99, 1}, ϑ₀ ∈ {0, "
    "random}, ε_angle ∈ {1°, 5°}, α_a ∈ {0.1, 0.2, 0.3, 0.9}, η_F ∈ {0.5, 0.9, 0.99} "
    "(for C4.11, η_F alone varied, unlike Table 4-3's studies): the thesis' intervals, not "
    "THESIS-AC §10's wider grids (q down to 1e-5, λ from 0, η_c from 0.5, ε_angle 0.1° and "
    "20°), to fit the budget; so C8.6–C8.8 test 'little influence inside the interval' "
    "and not the degradation outside it. Random ϑ₀ (`policy_init=uniform`) draws each "
    "entry from U(−3, 3) V, the action box. C8.11 compares the M2 range of α_a, λ, η_c, "
    "η_F and q over their swept values (α_a ×1/3 and ×3 around 0.3; q ×1/10 and ×10, a wider "
    "factor, so the comparison favours q rather than α_a).",
    "- The success flag (|θ| < 0.1 over the last 0.5 s) is judged on the exploring "
    "trials (σ = 1 V): VAC rarely holds it 5 trials in a row (M4 'never') although its "
    "greedy policy swings up (C4.5, C4.6).",
    "- Angle test ∠(w_{k+1}, w_k) ≤ 1° (Algorithm 4.1 prints ∠(w_k, w_{k−1})); a zero w "
    "fails it; after an update the re-solved w is the next reference. No minimum spacing "
    "between updates (C4.9 counts them).",
    "- Forgetting: LSTD-Q A ← η_c A + (1 − η_c) A₀, b ← η_c b, e ← η_c e for VAC and "
    "NAC (eq 4-10, 4-16); for the TD critics η_c scales w and its trace only (the "
    "thesis defines η_c for LSTD alone).",
    "- TD-NAC: Table 4-4's plain 'TD-NAC' column is read as the unnormalised one (η_c = 0,"
    " the text's condition for it to learn); `nac-td-norm` is the 'Normalized TD-NAC' "
    "column.",
    "- SAC has no parameters in the thesis; ours (α_a = 0.005, α_c = 0.2, λ = 0.95, the "
    "same for both critics, A₀ = 10⁻³ I for LSTD) come from a short one-seed tuning.",
    "- ψ, the Fisher estimate and the actor step use the unclipped action (Appendix "
    "A-1-2); the reward penalises the clipped one (the environment's).",
    "- The arm (not in the thesis; our defaults in tasks/arm-regulator.toml, not run by "
    "this script): all five actor-critics learn there, 3 repetitions each, in "
    "[actor-critic-arm.md](actor-critic-arm.md), with why the earlier defaults of "
    "`vac-lstd`, `vac-td` (actor steps ~10× too large for the arm's vanilla gradient) and "
    "`nac-lstd` (an undamped natural gradient, `q_w`) did not.",
    "- Setup: `vac-setup` and `nac-setup` learn from scratch on lrsel's `setup` twin of the "
    "pendulum (friction, gearbox inertia, one-step delay, finite-difference velocity, "
    "faults, reward from the sensors); the delay is present as in the thesis' VAC/NAC "
    "setup runs. lrsel has no model observer and no trial abort/rollback (4-2-5), so "
    "those are absent. VGBP's setup claims (C8.3–C8.5) use `vgbp-setup`: VGBP-LSTD "
    "on the same `setup` twin with its learned process model as the predictor of the "
    "delayed state (`predictor=model`), as the thesis did (6-7-1); VAC has no predictor "
    "(the delay present, as in 4-2-5). C8.5's swings are greedy rollouts of the saved "
    "agents on the `setup` twin (true state counted). `lrsel mismatch pendulum-swingup "
    "--agent vac-lstd,nac-lstd` works with these agents unchanged.",
]


CURVES = ("vac", "nac", "vac-td", "nac-td", "nac-td-norm", "sac-td", "sac-lstd", "vgbp-lstd")
"""The studies of the learning-curve figure (Figures 4-9, 4-10 and 8-1)."""


PANELS = (
    ("chapter 4 (Figs. 4-9, 4-10): VAC, NAC, their TD versions, SAC",
     ("vac", "nac", "vac-td", "nac-td", "nac-td-norm", "sac-td", "sac-lstd")),
    ("chapter 8 (Fig. 8-1a): VAC and VGBP-LSTD", ("vac", "vgbp-lstd")),
)  # fmt: skip


def plot_curves(m: dict, names: list[str], out: Path) -> Path:
    """Mean return per trial and its 95 % t-band over the finished repetitions of each
    study (the arrays ``measure`` read, so the figure and the tables use the same files);
    one panel per thesis figure group (``PANELS``). The y range follows the mean curves
    (a band of few repetitions may leave it)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(13, 4.8), sharey=True)
    colours = {k: f"C{i}" for i, k in enumerate(CURVES)}
    means = []
    for ax, (title, group) in zip(axes, PANELS, strict=True):
        for k in (k for k in group if k in names):
            ret = m[k]["ret"]
            x = np.arange(1, ret.shape[1] + 1)
            mean = ret.mean(axis=0)
            means.append(mean)
            ax.plot(x, mean, lw=1.2, color=colours[k], label=f"{k} (n={ret.shape[0]})")
            if ret.shape[0] > 1:
                h = stats.t.ppf(0.975, ret.shape[0] - 1) * ret.std(axis=0, ddof=1)
                h /= math.sqrt(ret.shape[0])
                ax.fill_between(x, mean - h, mean + h, color=colours[k], alpha=0.2, lw=0)
        ax.axhline(ZERO_RETURN, color="0.5", ls=":", lw=1, label="zero action")
        ax.set_xlabel("trial")
        ax.set_title(title, fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend(loc="lower right", fontsize=8, ncol=2)
    if means:
        lo, hi = min(float(x.min()) for x in means), max(float(x.max()) for x in means)
        lo, pad = min(lo, ZERO_RETURN), 0.1 * (hi - min(lo, ZERO_RETURN))
        axes[0].set_ylim(lo - pad, hi + pad)
    axes[0].set_ylabel("return per trial (95 % band over repetitions)")
    fig.suptitle("pendulum swing-up, nominal model")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.stem}.tmp{out.suffix}")
    fig.savefig(tmp, dpi=120)
    plt.close(fig)
    tmp.replace(out)
    return out


def counts_line(m: dict, sweep: dict | None, all_studies: list[Study]) -> str:
    """The repetition × trial counts actually used per study (from the finished files)."""
    parts = [f"`{s.name}` {m[s.name]['n']} × {m[s.name]['trials']}" for s in all_studies
             if s.name in m]  # fmt: skip
    text = "Repetitions × trials used (counted from the finished files): " + (
        ", ".join(parts) or "none"
    )
    missing = [s.name for s in all_studies if s.name not in m]
    if missing:
        text += "; not run (or only files of another configuration): " + ", ".join(
            f"`{k}`" for k in missing
        )
    if sweep:
        pts = {(k, v): r for k, series in sweep.items() for v, r in series.items()}
        ns = sorted({(r["n"], r["trials"]) for r in pts.values()})
        text += (f"; `{SWEEP_NAME}` (C8.6–C8.11): {len({id(r) for r in pts.values()})} points"
                 " at " + ", ".join(f"{n} × {t}" for n, t in ns))  # fmt: skip
    return text + "."


def write_doc(root: Path, doc: Path, all_studies: list[Study], args) -> None:
    m = {s.name: r for s in all_studies if (r := measure(root, s)) is not None}
    g = {k: greedy_metrics(root, k, reps=m[k]["reps"]) for k in ("vac", "vgbp-lstd") if k in m}
    g |= {k: greedy_metrics(root, k, "setup", m[k]["reps"]) for k in ("vac-setup", "vgbp-setup")
          if k in m}  # fmt: skip
    grad = gradient_metrics(root, m["gradients"]["reps"]) if "gradients" in m else None
    sweep = sweep_series(root)
    cmd = "python scripts/reproduce_ac.py" + (" --full" if args.full else (
        f" --reps {args.reps} --trials {args.trials} --sweep-reps {args.sweep_reps} "
        f"--sweep-trials {args.sweep_trials}"))  # fmt: skip
    rows = claims(m, g, g.get("vgbp-lstd"), grad, cmd, sweep)
    fig_dir = doc.parent / "figures"
    curves = [k for k in CURVES if k in m]
    fig = plot_curves(m, curves, fig_dir / "ac_pendulum.png") if curves else None
    lines = [
        "# Actor-critic: our measurements beside the thesis' claims (chapters 4 and 8)",
        "",
        f"Generated by `{cmd}` (run folders under `{args.out}`). Every study is the pendulum "
        "swing-up, seed 0, nominal model unless its name ends in `-setup` (lrsel's `setup` "
        "twin). The thesis ran 48 × 200 in chapter 4 and 20 in chapter 8; `--full` runs "
        "its counts. Confidence intervals are 95 % t-intervals over repetitions (the "
        "median's is the order-statistic interval); orderings without non-overlapping "
        "intervals are tendencies.",
        "",
        counts_line(m, sweep, all_studies),
        "",
        "The arm defaults of these agents and the evidence for them: "
        "[actor-critic-arm.md](actor-critic-arm.md).",
        "",
        "Metrics (THESIS-AC §0.6): M1 = first trial at which the mean curve has come 90 % "
        "of the way from its first to its final value (final = mean of the last 10 % of "
        "trials), and the 95 % band time; M2 = final return; M4 = first trial from which the"
        " success flag (|θ| < 0.1 over the last 0.5 s) holds for 5 trials; M5 = greedy "
        "swings; M6 = divergence (10 trials in a row below the zero-action return "
        f"{ZERO_RETURN} after the first quarter of the trials, 10 identical returns in a row "
        "— every action clipped, ϑ run away — or a failed repetition); "
        "M7 = actor updates per trial; M8 = angle spread.",
        "",
        "| claim | thesis | thesis value | measured | verdict | command → study |",
        "|---|---|---|---|---|---|",
    ]
    for cells in rows:
        lines.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
    lines += ["", "## All studies", "",
              "| study | agent, overrides | reps × trials | final return (95 % CI) | M1 90 % "
              "/ band (trials) | M4 median | success (last 10 %) | M6 | updates/trial |",
              "|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for s in all_studies:
        r = m.get(s.name)
        what = f"{s.agent} " + " ".join(f"{k}={v}" for k, v in s.overrides.items())
        if s.variant != "nominal":
            what += f" (on `{s.variant}`)"
        if r is None:
            lines.append(f"| `{s.name}` | {what} | not run, or another configuration ({s.reps}"
                         f" × {s.trials} planned) |"
                         " | | | | | |")  # fmt: skip
            continue
        upd = r.get("updates_per_trial")
        m4s = r["m4"][np.isfinite(r["m4"])]
        m4 = f"{np.median(m4s):.0f} ({m4s.size}/{r['n']} reps)" if m4s.size else "never"
        lines.append(
            f"| `{s.name}` | {what} | {r['n']} × {r['trials']} | {fmt_ci(r['final'])} | "
            f"{r['t90']} / {r['band']} | {m4} | {100 * r['success_final']:.0f} % | "
            f"{100 * r['m6']:.0f} % | {'' if upd is None else f'{upd.mean():.1f}'} |"
        )
    if sweep:
        lines += ["", f"## The VAC sweep `{SWEEP_NAME}` (C8.6–C8.11)", "",
                  "One parameter varied at a time around the tuned values (base: q = 1e-3, "
                  "λ = 0.6, η_c = 0.99, ϑ₀ = 0, ε_angle = 1°, α_a = 0.3, η_F = 0.9); the base "
                  "point "
                  "appears in every parameter's rows.", "",
                  "| parameter | value | reps × trials | M2 final return (95 % CI) | M1 per rep "
                  "(95 % CI) | M1 of the mean curve | M7 updates/trial |",
                  "|---|---|---|---|---|---|---|"]  # fmt: skip
        for key, series in sweep.items():
            for value, r in sorted(series.items(), key=lambda kv: _sort_key(kv[0])):
                upd = r.get("updates_per_trial")
                lines.append(
                    f"| {SYMBOL.get(key, key)} | {value} | {r['n']} × {r['trials']} | "
                    f"{fmt_ci(r['final'])} | {fmt_ci(r['m1_ci'], 1)} | {r['t90']} | "
                    f"{'' if upd is None else f'{np.mean(upd):.1f}'} |"
                )
    if fig:
        lines += ["", f"![learning curves]({fig.relative_to(doc.parent).as_posix()})", "",
                  "Figure: mean return per trial and its 95 % t-band over the repetitions "
                  "(n in the legend; the same finished files as the tables). Left: VAC, NAC, "
                  "TD-VAC, TD-NAC (unnormalised and normalised) and SAC (TD and LSTD "
                  "critics), as Figures 4-9 and 4-10; right: VAC and VGBP-LSTD, as Figure "
                  "8-1a. The thesis' figures are lost in its text, so only the shapes its "
                  "words describe can be compared."]  # fmt: skip
    lines += ["", "## Readings and choices behind these numbers", "", *NOTES]
    doc.parent.mkdir(parents=True, exist_ok=True)
    tmp = doc.with_suffix(".tmp")
    tmp.write_text("\n".join(lines) + "\n")
    tmp.replace(doc)
    print(f"wrote {doc}")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--full", action="store_true", help="the thesis' counts (48 x 200; 20 x 200)")
    p.add_argument("--reps", type=int, default=4)
    p.add_argument("--trials", type=int, default=60)
    p.add_argument("--sweep-reps", type=int, default=2)
    p.add_argument("--sweep-trials", type=int, default=40)
    p.add_argument("--div-reps", type=int, default=2)
    p.add_argument("--div-trials", type=int, default=30)
    p.add_argument("--gradient-seeds", type=int, default=30)
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--out", default="runs/reproduce_ac")
    p.add_argument("--doc", default=str(ROOT / "docs/results/actor-critic.md"))
    p.add_argument(
        "--only",
        nargs="*",
        help=f"run only these studies ({SWEEP_NAME}: the VAC sweep of C8.6-C8.11)",
    )
    p.add_argument("--report-only", action="store_true")
    args = p.parse_args(argv)
    if args.full:
        args.reps, args.trials, args.sweep_reps, args.sweep_trials = 48, 200, 48, 200
        args.div_reps, args.div_trials, args.gradient_seeds = 20, 200, 100
    root = Path(args.out)
    all_studies = studies(args)
    names = [s.name for s in all_studies] + [SWEEP_NAME]
    unknown = [k for k in args.only or [] if k not in names]
    if unknown:
        print(f"error: unknown study {', '.join(unknown)}; accepted: {', '.join(names)}",
              file=sys.stderr)  # fmt: skip
        return 2
    try:
        if not args.report_only:
            for s in all_studies:
                if args.only and s.name not in args.only:
                    continue
                run_study(s, root, args.workers)
            if not args.only or SWEEP_NAME in args.only:
                run_vac_sweep(args.sweep_reps, args.sweep_trials, root, args.workers)
        write_doc(root, Path(args.doc), all_studies, args)
    except UserError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
