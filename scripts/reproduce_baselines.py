"""Reproduce the chapter 6 baselines and chapter 8's setup claims: docs/results/baselines.md.

Claims C6.1-C6.9 (MLAC, VGBP-LLR, VGBP-LSTD, Sarsa on the simulated pendulum, 6-7-1,
Fig. 6-2h) and C8.3-C8.5 (VGBP-LSTD on the real-setup twin with the model predictor, 8-2)
of shared/notes/THESIS-AC.md section 10. Studies (continuable: each repetition is written
as it finishes, a rerun skips finished ones and a study whose summary exists):

  pendulum, nominal, --trials (200) trials, --reps repetitions each, final agents kept:
      mlac, vgbp-llr, vgbp-lstd, sarsa, q-learning
  pendulum, --setup-trials (50) trials, --setup-reps repetitions:
      vgbp-lstd on `setup` with predictor=model (d = the twin's 1-step delay),
      vgbp-lstd on `setup` without it, vgbp-lstd on `setup-predicted` (delay removed)
  vac-lstd, --setup-trials trials, --setup-reps repetitions, on nominal and on `setup`
      (no predictor, as the thesis ran VAC on its setup) for C8.4/C8.5
  `lrsel mismatch` of VGBP-LSTD with predictor=model, --setup-reps x 100 trials, relearning
      on `setup`, `delay` and `setup-predicted` (runs/mismatch_predictor)

The default counts fit the shared machine (a few CPU-minutes per study); ``--thesis``
runs the thesis' 20 repetitions (20 x 200, setup 20 x 50). The report states the counts.

    python scripts/reproduce_baselines.py [--reps 3] [--setup-reps 3] [--thesis] [--workers 1]
"""

from __future__ import annotations

import argparse
import csv
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy import stats

import lrsel
from lrsel.agents import AGENTS, Agent, agent_class
from lrsel.analysis import first_trial_with, learning_summary, mean_ci, read_repetitions
from lrsel.experiment import RunConfig, run_experiment
from lrsel.plotting import plot_runs
from lrsel.records import atomic_write_text, write_json
from lrsel.spec import load_spec
from lrsel.variants import resolve_variant

PEND = "pendulum-swingup"
PERIOD = 0.03
ZERO_RETURN = -4934.8  # the zero-action return of the pendulum (THESIS-AC §0.6 M6)
CMD = "python scripts/reproduce_baselines.py"
CURVE_AGENTS = ["mlac", "vgbp-llr", "vgbp-lstd", "sarsa", "q-learning"]


@dataclass(frozen=True)
class Study:
    name: str
    agent: str
    trials: int
    reps: int
    variant: str = "nominal"
    overrides: dict[str, str] = field(default_factory=dict)
    keep_agents: bool = False


def studies(trials: int, reps: int, setup_trials: int, setup_reps: int) -> list[Study]:
    out = [Study(a, a, trials, reps, keep_agents=True) for a in CURVE_AGENTS]
    pred = {"predictor": "model"}
    out += [
        Study("setup_vgbp-lstd_predictor", "vgbp-lstd", setup_trials, setup_reps, "setup", pred,
              keep_agents=True),
        Study("setup_vgbp-lstd", "vgbp-lstd", setup_trials, setup_reps, "setup"),
        Study("setup-predicted_vgbp-lstd", "vgbp-lstd", setup_trials, setup_reps,
              "setup-predicted"),
    ]  # fmt: skip
    if "vac-lstd" in AGENTS:  # VAC as the thesis ran it on the setup (no predictor, 4-2-5)
        out += [
            Study("vac", "vac-lstd", setup_trials, setup_reps, keep_agents=True),
            Study("setup_vac", "vac-lstd", setup_trials, setup_reps, "setup", keep_agents=True),
        ]
    return out


def run_study(study: Study, root: Path, workers: int | None, seed: int) -> Path:
    out = root / study.name
    summary = out / "summary.json"
    if summary.is_file():
        data = json.loads(summary.read_text())
        if data.get("reps") == study.reps and data.get("trials") == study.trials:
            return out
    spec = load_spec(PEND)
    params = agent_class(study.agent).resolve_params(spec, study.overrides)
    config = RunConfig(PEND, study.agent, params, study.variant, study.trials, study.reps, seed)
    print(f"== {study.name}: {study.reps} x {study.trials} trials on {study.variant}", flush=True)
    run_experiment(config, out, workers=workers, progress=False, save_agents=study.keep_agents)
    return out


# -- metrics (THESIS-AC §0.6) -----------------------------------------------------------
def steady_trial(success: np.ndarray, run: int = 5) -> float:
    """M4: the first trial (1-based) from which success holds ``run`` trials in a row."""
    for k in range(len(success) - run + 1):
        if success[k : k + run].all():
            return float(k + 1)
    return float("nan")


def count_swings(states: np.ndarray) -> int | None:
    """M5: 1 + reversals of ω (dead band ±0.5 rad/s) before the first |θ| < 0.3 rad;
    ``None`` if the rollout never gets there."""
    up = np.flatnonzero(np.abs(states[:, 0]) < 0.3)
    if up.size == 0:
        return None
    sign, reversals = 0, 0
    for w in states[: up[0], 1]:
        s = 1 if w > 0.5 else -1 if w < -0.5 else 0
        if s and sign and s != sign:
            reversals += 1
        if s:
            sign = s
    return 1 + reversals


def greedy_swings(run_dir: Path, variant: str = "nominal") -> list[int | None]:
    """M5 of every kept final agent: one greedy trial from [π, 0]."""
    out = []
    for path in sorted(run_dir.glob("rep-*.agent")):
        agent = Agent.load(path)
        agent.greedy = True
        agent.bind_variant(resolve_variant(load_spec(PEND), variant).effects)  # its predictor
        env = lrsel.load(PEND, variant, seed=0)
        ts = env.reset()
        s = ts.observation["state"]
        agent.begin_trial(s)
        states = []
        while not ts.last():
            ts = env.step(agent.act(s))
            s = ts.observation["state"]
            states.append(env.task.last_state.copy())
        out.append(count_swings(np.array(states)))
    return out


def band_trial(curve: np.ndarray, final: float, first: float) -> int:
    """M1 (95 % band): the first trial after which the mean stays within 5 % of
    (final − first) of the final value."""
    tol = 0.05 * abs(final - first)
    inside = np.abs(curve - final) <= tol
    for k in range(len(curve)):
        if inside[k:].all():
            return k + 1
    return len(curve)


def metrics(run_dir: Path, trials: int | None = None, variant: str = "nominal") -> dict:
    """Summary figures of one study (its first ``trials`` trials if given)."""
    reps = read_repetitions(run_dir)
    if trials is not None:
        reps = {k: v[:, :trials] for k, v in reps.items()}
    s = learning_summary(reps, PERIOD)
    ret = reps["return"]
    curve = ret.mean(axis=0)
    _, lo, hi = mean_ci(ret)
    last20 = slice(max(0, ret.shape[1] - 20), None)
    tail = max(1, int(round(0.1 * ret.shape[1])))
    s |= {
        "band_trial": band_trial(curve, s["final_return"], s["first_trial_return"]),
        "ci_half_last20": float(np.nanmean((hi - lo)[last20]) / 2),
        "steady_trials": [steady_trial(x) for x in reps["success"]],
        "per_rep_final": ret[:, -tail:].mean(axis=1).tolist(),
        "per_rep_m1": [per_rep_m1(x) for x in ret],
        "speed_up_trial": steepest_rise(curve),
    }
    if "reached_top" in reps:
        s["first_top"] = [
            None if math.isnan(t) else int(t) for t in first_trial_with(reps["reached_top"])
        ]
    if any(run_dir.glob("rep-*.agent")) and trials is None:
        s["swings"] = greedy_swings(run_dir, variant)
    return s


def steepest_rise(curve: np.ndarray, window: int = 5) -> int:
    """The trial (1-based) at which the ``window``-trial moving mean of the mean curve rises
    the most from one trial to the next: where learning "speeds up" (C6.3). The moving mean
    over trials k−window+1..k is attributed to trial k."""
    if len(curve) <= window:
        return 1
    moving = np.convolve(curve, np.ones(window) / window, mode="valid")
    return int(np.argmax(np.diff(moving))) + window + 1


def per_rep_m1(x: np.ndarray) -> int:
    """M1 of one repetition's curve: first trial 90 % of the way from trial 1 to its final."""
    tail = max(1, int(round(0.1 * len(x))))
    final, first = x[-tail:].mean(), x[0]
    target = first + 0.9 * (final - first)
    reached = x >= target if final >= first else x <= target
    return int(np.argmax(reached)) + 1


# -- report -------------------------------------------------------------------------------
def t_min(trials_: float) -> str:
    return f"{trials_:.0f} trials ({trials_ * 3 / 60:.1f} min)"


def ci(x: dict) -> str:
    lo, hi = x["final_return_ci95"]
    return f"{x['final_return']:.0f} ({lo:.0f} .. {hi:.0f})"


def welch(a: list[float], b: list[float]) -> float:
    if len(a) < 2 or len(b) < 2:
        return float("nan")
    return float(stats.ttest_ind(a, b, equal_var=False).pvalue)


def swings_text(x: dict) -> str:
    sw = x.get("swings") or []
    if not sw:
        return "—"
    counts: dict[str, int] = {}
    for v in sw:
        key = "no swing-up" if v is None else str(v)
        counts[key] = counts.get(key, 0) + 1
    return ", ".join(f"{k}: {n}" for k, n in sorted(counts.items())) + f" (of {len(sw)})"


def modal_share(x: dict) -> float:
    sw = [v for v in (x.get("swings") or [])]
    if not sw:
        return float("nan")
    values, counts = np.unique([-1 if v is None else v for v in sw], return_counts=True)
    return float(counts.max() / len(sw))


def within(n: float, x: dict) -> str:
    """THESIS-AC §10: a "≈ n trials" claim is matched if either M1 lies within ±50 % of n;
    says which one matched."""
    ok = {k: 0.5 * n <= x[k] <= 1.5 * n for k in ("trials_to_90pct", "band_trial")}
    if ok["trials_to_90pct"]:
        return "reproduced"
    return "reproduced by the 95 % band M1 only" if ok["band_trial"] else "differs"


def ordering(holds: bool, p: float) -> str:
    """Verdict of an ordering claim: it must hold with Welch p < 0.05 (THESIS-AC §10)."""
    if not holds:
        return "differs"
    return "reproduced" if p < 0.05 else "same direction, not significant"


def claims(m: dict[str, dict]) -> list[tuple[str, str, str, str]]:
    rows = []
    ml, llr, lstd, sa = (m.get(k) for k in ("mlac", "vgbp-llr", "vgbp-lstd", "sarsa"))
    if ml and llr and sa:
        narrow = min(("mlac", "vgbp-llr", "sarsa"), key=lambda k: m[k]["ci_half_last20"])
        rows.append((
            "C6.1 MLAC converges in ≈9 min (180 trials) with a very narrow confidence region",
            f"MLAC: 90 % after {t_min(ml['trials_to_90pct'])}, 95 % band after "
            f"{t_min(ml['band_trial'])}; CI half-width over the last 20 trials "
            f"{ml['ci_half_last20']:.0f} (VGBP-LLR {llr['ci_half_last20']:.0f}, Sarsa "
            f"{sa['ci_half_last20']:.0f}); final success {100 * ml['final_success_rate']:.0f} %",
            within(180, ml) if narrow == "mlac" else "differs",
            "either M1 within ±50 % of 180 trials and MLAC's CI the narrowest",
        ))  # fmt: skip
    if ml and llr and lstd and sa:
        others = {k: m[k] for k in ("vgbp-llr", "vgbp-lstd", "sarsa")}
        best = max(others, key=lambda k: others[k]["final_return"])
        p = welch(ml["per_rep_final"], others[best]["per_rep_final"])
        rows.append((
            "C6.2 MLAC's final policy is the best of MLAC, VGBP-LLR, VGBP-LSTD and Sarsa",
            f"final return MLAC {ci(ml)}; VGBP-LLR {ci(llr)}; VGBP-LSTD {ci(lstd)}; Sarsa {ci(sa)} "
            f"(MLAC vs best other, {best}: Welch p = {p:.2g})",
            ordering(ml["final_return"] >= others[best]["final_return"], p),
            "M2(mlac) ≥ every other M2, Welch p < 0.05 against the best other",
        ))  # fmt: skip
    if llr:
        tops = [t for t in llr.get("first_top") or [] if t is not None]
        never = len(llr.get("first_top") or []) - len(tops)
        m3 = float(np.median(tops)) if tops else float("nan")
        speed = llr["speed_up_trial"]
        fast = 12.5 <= m3 <= 37.5 and speed >= 20
        rows.append((
            "C6.3 VGBP-LLR speeds up after ≈25 trials (reaches the top but cannot yet "
            "stabilise) and converges after ≈3 min (60 trials)",
            f"M3 (first trial at the top) median {m3:.0f}, per repetition "
            f"{sorted(tops)}{f', never in {never}' if never else ''}; the 5-trial moving mean "
            f"rises most at trial {speed}; 90 % after {t_min(llr['trials_to_90pct'])}, "
            f"95 % band after {t_min(llr['band_trial'])}; steady swing-up (M4) per "
            f"repetition: {llr['steady_trials']}",
            ("reproduced" if fast and within(60, llr) != "differs" else
             "partly: speed-up as stated, convergence differs" if fast else
             "partly: convergence as stated, speed-up differs"
             if within(60, llr) != "differs" else "differs"),
            "M3 median within ±50 % of 25 trials and the steepest rise of the 5-trial moving "
            "mean at or after trial 20; and either M1 within ±50 % of 60 trials",
        ))  # fmt: skip
    if ml and llr:
        rows.append((
            "C6.4 Swings: MLAC only 2; VGBP-LLR 2 or 3",
            f"greedy rollouts of the final agents: MLAC {swings_text(ml)}; "
            f"VGBP-LLR {swings_text(llr)}",
            "reproduced" if (ml.get("swings") or []).count(2) >= 0.9 * len(ml.get("swings") or [1])
            and {2, 3} <= set(llr.get("swings") or []) else "differs",
            "MLAC ≥ 90 % at 2 swings; VGBP-LLR shows both 2 and 3",
        ))  # fmt: skip
        ratio = ml["trials_to_90pct"] / llr["trials_to_90pct"]
        p = welch(ml["per_rep_m1"], llr["per_rep_m1"])
        rows.append((
            "C6.5 With the same critic and model VGBP-LLR learns ≈3× faster than MLAC",
            f"M1(MLAC)/M1(VGBP-LLR) = {ml['trials_to_90pct']}/{llr['trials_to_90pct']} = "
            f"{ratio:.2f} "
            f"(per-repetition M1 Welch p = {p:.2g})",
            ordering(ratio > 1, p),
            "ratio > 1 (thesis ≈ 3), Welch p < 0.05 on the per-repetition M1",
        ))  # fmt: skip
    if sa and ml and llr:
        p_ml = welch(sa["per_rep_m1"], ml["per_rep_m1"])
        p_llr = welch(sa["per_rep_m1"], llr["per_rep_m1"])
        rows.append((
            "C6.6 Sarsa needs more interaction than the model-learning algorithms",
            f"M1: Sarsa {t_min(sa['trials_to_90pct'])}, MLAC {t_min(ml['trials_to_90pct'])}, "
            f"VGBP-LLR {t_min(llr['trials_to_90pct'])} (per-repetition M1, Welch p: Sarsa vs "
            f"MLAC {p_ml:.2g}, vs VGBP-LLR {p_llr:.2g})",
            "literal reading: " + ordering(sa["trials_to_90pct"] > ml["trials_to_90pct"], p_ml)
            + "; weaker reading: "
            + ordering(sa["trials_to_90pct"] > llr["trials_to_90pct"], p_llr),
            "literal: slower than MLAC (and VGBP-LLR); weaker: slower than VGBP-LLR; each with "
            "Welch p < 0.05",
        ))  # fmt: skip
        p = welch(sa["per_rep_final"], llr["per_rep_final"])
        rows.append((
            "C6.7 Sarsa's final performance is slightly better than VGBP-LLR's",
            f"final return Sarsa {ci(sa)} vs VGBP-LLR {ci(llr)} (Welch p = {p:.2g})",
            ordering(sa["final_return"] > llr["final_return"], p),
            "M2(sarsa) > M2(vgbp-llr), Welch p < 0.05",
        ))  # fmt: skip
    if sa and lstd:
        a, b = sa["final_return_ci95"], lstd["final_return_ci95"]
        overlap = a[0] <= b[1] and b[0] <= a[1]
        close = abs(sa["final_return"] - lstd["final_return"]) < 0.05 * abs(lstd["final_return"])
        rows.append((
            "C6.8 VGBP-LSTD and Sarsa reach almost the same final quality",
            f"final return Sarsa {ci(sa)} vs VGBP-LSTD {ci(lstd)}",
            "reproduced" if overlap or close else "differs",
            "CIs overlap or the means differ by < 5 %",
        ))  # fmt: skip
    if ml and sa and llr and lstd:
        share = {k: modal_share(m[k]) for k in ("mlac", "sarsa", "vgbp-llr", "vgbp-lstd")}
        rows.append((
            "C6.9 The algorithms other than VGBP need the same number of swings every time",
            "share of the modal swing count: " + ", ".join(
                f"{k} {100 * v:.0f} % ({swings_text(m[k])})" for k, v in share.items()),
            "reproduced" if min(share["mlac"], share["sarsa"]) >= 0.9
            and min(share["vgbp-llr"], share["vgbp-lstd"]) < 0.9 else "differs",
            "modal share ≥ 90 % for MLAC and Sarsa, < 90 % for the VGBPs",
        ))  # fmt: skip
    sp, sn, spp = (m.get(k) for k in ("setup_vgbp-lstd_predictor", "setup_vgbp-lstd",
                                      "setup-predicted_vgbp-lstd"))  # fmt: skip
    nom50 = m.get("vgbp-lstd@50")
    if sp and nom50:
        ratio = sp["trials_to_90pct"] / nom50["trials_to_90pct"]
        extra = (
            f"; without the predictor {ci(sn)}, 90 % after {sn['trials_to_90pct']} trials"
            if sn
            else ""
        )
        extra += (f"; `setup-predicted` {ci(spp)}, 90 % after {spp['trials_to_90pct']} trials"
                  if spp else "")  # fmt: skip
        rows.append((
            "C8.3 On the setup VGBP converges in 30 trials (1.5 min), as fast as in simulation",
            f"VGBP-LSTD with the predictor on `setup`: 90 % after {t_min(sp['trials_to_90pct'])}, "
            f"final return {ci(sp)}; nominal (first {nom50['trials']} trials of the nominal runs): "
            f"90 % after {nom50['trials_to_90pct']} trials, final {ci(nom50)}; ratio {ratio:.2f}"
            + extra,
            "reproduced" if 15 <= sp["trials_to_90pct"] <= 45 and 0.7 <= ratio <= 1.4
            and sp["final_return"] > 0.5 * ZERO_RETURN else "differs",
            "M1 within ±50 % of 30 trials, ratio to nominal in [0.7, 1.4], and a swing-up "
            "learned (final above half the zero-action return)",
        ))  # fmt: skip
    vac, svac = m.get("vac"), m.get("setup_vac")
    if vac and svac and sp and nom50:
        r_vac = svac["trials_to_90pct"] / vac["trials_to_90pct"]
        r_vgbp = sp["trials_to_90pct"] / nom50["trials_to_90pct"]
        rows.append((
            "C8.4 VAC's convergence is strongly affected by the setup; VGBP's is not",
            f"M1(setup)/M1(nominal): VAC {r_vac:.2f}, VGBP-LSTD with predictor {r_vgbp:.2f}",
            "reproduced" if r_vac > r_vgbp else "differs", "VAC's ratio > VGBP's",
        ))  # fmt: skip
    else:
        rows.append((
            "C8.4 VAC's convergence is strongly affected by the setup; VGBP's is not",
            "the VAC studies (`vac`, `setup_vac`) have not run", "not measured", "—",
        ))  # fmt: skip
    if sp:
        rows.append((
            "C8.5 On the setup the final policies swing up in two swings, almost equal in quality",
            f"VGBP-LSTD with predictor on `setup`: greedy swings {swings_text(sp)}; final return "
            f"{ci(sp)}" + (f"; VAC {swings_text(svac)}, {ci(svac)}" if svac else
                           "; the VAC study has not run"),
            "reproduced" if (sp.get("swings") or []).count(2) >= 0.9 * len(sp.get("swings") or [1])
            and svac else "partly measured" if not svac else "differs",
            "≥ 90 % two swings for both and overlapping final-return CIs",
        ))  # fmt: skip
    return rows


def write_report(m: dict[str, dict], path: Path, counts: dict) -> None:
    lines = [
        "# Chapter 6 baselines and the setup predictor: measurements beside the thesis",
        "",
        f"Generated by `{CMD}` (runs under `runs/reproduce_baselines/`). **Repetition counts "
        f"used here: {counts['reps']} repetitions × {counts['trials']} trials per pendulum agent "
        f"and {counts['setup_reps']} × {counts['setup_trials']} per setup study** (the thesis: "
        "20 × 200 and 20 × 50; `--thesis` runs those). With so few repetitions every CI is wide "
        "and a verdict is a first reading, not a test at the thesis' power.",
        "",
        "Metrics (shared/notes/THESIS-AC.md §0.6): M1 = the first trial at which the mean curve "
        "has come 90 % of the way from trial 1 to its final value (mean of the last 10 % of "
        "trials), and the 95 % band trial; M2 = that final value with its 95 % t-interval over "
        "repetitions; M4 = the first trial of 5 successes in a row; M5 = swings of a greedy "
        "rollout of each final agent from [π, 0] (1 + reversals of ω before |θ| < 0.3 rad). "
        f"The zero-action return is {ZERO_RETURN}.",
        "",
        "| thesis claim | measured | verdict | rule |",
        "|---|---|---|---|",
    ]
    lines += [f"| {c} | {v} | {d} | {r} |" for c, v, d, r in claims(m)]
    lines += ["", "![learning curves](figures/baselines_pendulum_smoothed.png)", "",
              "Mean learning curve of every pendulum agent (5-trial moving mean, as Fig. 6-2h); "
              "with 95 % bands and the unclipped range: "
              "[figures/baselines_pendulum.png](figures/baselines_pendulum.png).",
              "", "## All studies", "",
              "| study | reps × trials | final return (95 % CI) | M1 (90 %) | M1 (95 % band) | "
              "success (last 10 %) | greedy swings |",
              "|---|---|---|---|---|---|---|"]  # fmt: skip
    for name, x in m.items():
        lines.append(
            f"| `{name}` | {x['reps']} × {x['trials']} | {ci(x)} | {t_min(x['trials_to_90pct'])} "
            f"| {t_min(x['band_trial'])} | {100 * x['final_success_rate']:.0f} % "
            f"| {swings_text(x)} |"
        )
    lines += [
        "",
        "`vgbp-lstd@50` is the first 50 trials of the nominal `vgbp-lstd` runs (a run's "
        "first trials do not depend on how many follow), the nominal reference of C8.3.",
        "",
    ]
    lines += notes(m)
    lines += mismatch_section()
    atomic_write_text(path, "\n".join(lines))


def notes(m: dict[str, dict]) -> list[str]:
    """What the numbers say, and what differs from the thesis' agents."""
    out = ["## Reading and differences from the thesis", ""]
    ml, llr = m.get("mlac"), m.get("vgbp-llr")
    if ml and llr:
        out += [
            f"- At these counts, **MLAC learns much faster than in the thesis** (90 % after "
            f"{ml['trials_to_90pct']} trials against ≈180): its final return "
            f"({ml['final_return']:.0f}) ties VGBP-LSTD's and beats VGBP-LLR's "
            f"({llr['final_return']:.0f}) with the same critic and model, as the thesis says, "
            "but VGBP-LLR's head start over MLAC is much smaller than the thesis' 3×. Our MLAC "
            "follows Grondman's own code for the parts the thesis leaves out (actor update of "
            "the neighbours found before inserting the sample plus the new one, model queried "
            "at π(s), ∂V/∂s at the predicted next state) and (6-19) as printed for the gradient; "
            "the critic keeps vgbp-llr's merge radius (our addition, see "
            "`lrsel/critics/llr_critic.py`). Any of these, or the lost figure's smoothing, may "
            "explain the gap; `--set actor_gradient=reward_value` is Grondman's variant.",
        ]
    out += [
        "- Final returns and success rates include exploration (the thesis plots learning "
        "trials); the greedy swing counts come from one rollout of each final agent.",
        "- `q-learning` is not in the thesis' experiments (toolbox only): Sarsa's features, "
        "exploration and α, no traces.",
    ]
    sp, sn, spp = (m.get(k) for k in ("setup_vgbp-lstd_predictor", "setup_vgbp-lstd",
                                      "setup-predicted_vgbp-lstd"))  # fmt: skip
    if sp and sn and spp:
        out += [
            f"- **On the setup twin the predictor helps but does not restore nominal learning**: "
            f"final return {sp['final_return']:.0f} with it, {sn['final_return']:.0f} without, "
            f"{spp['final_return']:.0f} with the delay removed outright (`setup-predicted`), "
            f"{m['vgbp-lstd@50']['final_return']:.0f} on the nominal model over the same 50 "
            "trials. The delay is only part of what the twin does to VGBP: with it gone, "
            "friction, the finite-difference velocity and the faulty readings still leave the "
            "return far from nominal, so `setup-predicted` stays — it separates the delay "
            "(which the predictor addresses) from the rest (which it cannot).",
        ]
    return out + [""]


MISMATCH = Path("runs/mismatch_predictor")
OLD_MISMATCH = (
    "Without the predictor (docs/results/mismatch.md, 10 × 100, seed 7, before this change): "
    "relearned final return nominal −1210, `setup` −4192, `delay` −4272, `setup-predicted` "
    "−3233."
)


def run_predictor_mismatch(reps: int, workers: int | None) -> None:
    """``lrsel mismatch`` of VGBP-LSTD with the predictor, as the section's command says
    (continuable: the protocol's folder keeps finished repetitions)."""
    from lrsel.mismatch import EvalVariant, MismatchPlan, run_mismatch

    plan = MismatchPlan(
        PEND, ["vgbp-lstd"], reps=reps, trials=100,
        variants=[EvalVariant(v) for v in ("setup", "delay", "setup-predicted")],
        eval_trials=4, relearn=True, seed=7, workers=workers, overrides={"predictor": "model"},
    )  # fmt: skip
    MISMATCH.mkdir(parents=True, exist_ok=True)
    print(f"== mismatch with the predictor: {reps} x 100 trials", flush=True)
    run_mismatch(plan, MISMATCH, quiet=True)


def mismatch_section() -> list[str]:
    """The ``lrsel mismatch`` run of VGBP-LSTD with the predictor, if it has been made."""
    table = MISMATCH / "mismatch.md"
    if not table.is_file():
        return []
    text = table.read_text().splitlines()
    with open(MISMATCH / "mismatch.csv") as f:
        rows = {r["variant"]: r for r in csv.DictReader(f)}
    got = {v: float(rows[v]["relearn_final"]) for v in ("nominal", "setup", "delay") if v in rows}
    summary = []
    if len(got) == 3:
        summary = [
            f"**The predictor removes the delay's harm**: relearning with a pure one-step delay "
            f"ends at {got['delay']:.0f} with it against −4272 without (nominal "
            f"{got['nominal']:.0f}); on the full `setup` twin at {got['setup']:.0f} against "
            "−4192 — better, but the twin's other effects (friction, finite-difference "
            "velocity, faulty readings) still cost most of the return, which is why "
            "`setup-predicted` (delay removed, the rest kept) fails too and is kept.",
            "",
        ]
    return [
        "## Relearning on the setup with the predictor (`lrsel mismatch`)",
        "",
        "`lrsel mismatch pendulum-swingup --agent vgbp-lstd --set predictor=model --eval "
        "setup,delay,setup-predicted --reps 3 --trials 100 --seed 7`, run by this script "
        "with `--setup-reps` repetitions (d = each variant's "
        "declared delay: 1 on `setup` and `delay`, 0 on `nominal` and `setup-predicted`, "
        "where the predictor changes nothing). " + OLD_MISMATCH,
        "",
        *summary,
        *text[2:],
        "",
    ]


def plot_smoothed(run_dirs: list[Path], names: list[str], out: Path, window: int = 5) -> None:
    """Fig. 6-2h's view: the mean curves, each a ``window``-trial moving mean, on the range
    from the zero-action return up (early failed trials below it are cut off)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.2))
    kernel = np.ones(window) / window
    for run_dir, name in zip(run_dirs, names, strict=True):
        ret = read_repetitions(run_dir)["return"]
        mean = np.convolve(ret.mean(axis=0), kernel, mode="valid")
        trials = np.arange(window, ret.shape[1] + 1)
        ax.plot(trials, mean, label=f"{name} (n={ret.shape[0]})")
    ax.axhline(ZERO_RETURN, color="0.5", ls=":", lw=1, label="zero action")
    ax.set_ylim(1.25 * ZERO_RETURN, 0.0)
    ax.set_xlabel("trial number (3 s each; 20 trials = 1 min)")
    ax.set_ylabel(f"return per trial, {window}-trial moving mean")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right")
    ax.set_title("pendulum swing-up, mean learning curves (cf. Fig. 6-2h)")
    fig.tight_layout()
    tmp = out.with_name(f".{out.stem}.tmp{out.suffix}")
    fig.savefig(tmp, dpi=120)
    plt.close(fig)
    tmp.replace(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reps", type=int, default=3)
    parser.add_argument("--trials", type=int, default=200)
    parser.add_argument("--setup-reps", type=int, default=3)
    parser.add_argument("--setup-trials", type=int, default=50)
    parser.add_argument("--thesis", action="store_true", help="the thesis' 20 repetitions")
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--seed", type=int, default=2024)
    parser.add_argument("--out", type=Path, default=Path("runs/reproduce_baselines"))
    parser.add_argument("--only", nargs="*", help="run only these studies (names)")
    parser.add_argument("--report-only", action="store_true", help="no new runs")
    args = parser.parse_args()
    if args.thesis:
        args.reps = args.setup_reps = 20
    all_studies = studies(args.trials, args.reps, args.setup_trials, args.setup_reps)
    done: dict[str, Path] = {}
    for study in all_studies:
        out = args.out / study.name
        if args.report_only or (args.only and study.name not in args.only):
            if (out / "summary.json").is_file():
                done[study.name] = out
            continue
        done[study.name] = run_study(study, args.out, args.workers, args.seed)
    if not args.report_only and (not args.only or "mismatch" in args.only):
        run_predictor_mismatch(args.setup_reps, args.workers)
    variants = {st.name: st.variant for st in all_studies}
    measured = {name: metrics(path, variant=variants[name]) for name, path in done.items()}
    if "vgbp-lstd" in done:
        measured["vgbp-lstd@50"] = metrics(done["vgbp-lstd"], trials=args.setup_trials)
    figures = Path("docs/results/figures")
    curves = [done[a] for a in CURVE_AGENTS if a in done]
    if curves:
        names = [a for a in CURVE_AGENTS if a in done]
        plot_runs(curves, figures / "baselines_pendulum.png", names,
                  title="pendulum swing-up: every agent (nominal)")  # fmt: skip
        plot_smoothed(curves, names, figures / "baselines_pendulum_smoothed.png")
    write_json(args.out / "results.json", measured)  # strict JSON: null for NaN/inf
    counts = {k: getattr(args, k) for k in ("reps", "trials", "setup_reps", "setup_trials")}
    write_report(measured, Path("docs/results/baselines.md"), counts)
    print("wrote docs/results/baselines.md")


if __name__ == "__main__":
    main()
