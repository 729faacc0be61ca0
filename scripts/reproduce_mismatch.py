"""Run the model-mismatch protocol for every agent and write docs/results/mismatch.md.

Per task: learn on the nominal model, evaluate greedily on the ``setup`` twin, on
single-effect variants and on friction, delay and sensor-noise scans (transfer), and learn
again from scratch on the setup twin, its delay-free stand-in and with a one-step delay
(relearn), for VGBP-LSTD, VGBP-LLR, VGBP-TD, MLAC, Sarsa and Q-learning (``AGENTS``). On
the pendulum, VGBP-LSTD once more with the model predictor (``predictor=model``: it acts on
the state predicted over the twin's declared delay, as the thesis' agent did on its setup,
6-7-1), relearning on ``setup`` and ``delay``; and the actor-critic agents of chapter 4
(``AC_AGENTS``) learning on the nominal model and on the real ``setup`` twin, delay
included: the thesis removed the delay with a predictor for VGBP only (4-2-5, 4-3-1).

Each agent is its own protocol folder (``OUT/TASK/AGENT``, ``OUT/TASK+predictor/AGENT``,
``OUT/TASK+ac/AGENT``), so adding an agent never invalidates finished work, and protocols
run in ``AGENTS`` order (the cheapest and most needed first). Every protocol continues
where it stopped: running the command again skips finished repetitions (``lrsel.runs``),
and a larger ``--reps`` adds repetitions to the same folders. ``--report-only`` writes the
document from the protocols that finished, naming the ones that did not.

    python scripts/reproduce_mismatch.py [--reps 10] [--arm-reps 5] [--ac-reps N]
        [--ac-trials 100] [--workers N] [--agents A ...] [--tasks T ...] [--report-only]
        [--out runs/reproduce_mismatch]

The thesis-power run is the defaults (``--reps 10``, ``--arm-reps 5``, ``--ac-reps`` as
``--reps``).
"""

from __future__ import annotations

import argparse
import csv
import math
import subprocess
from pathlib import Path

import numpy as np

from lrsel.mismatch import (
    TABLE_COLUMNS,
    EvalVariant,
    MismatchPlan,
    parse_scan,
    plot_scans,
    run_mismatch,
    write_tables,
)

AGENTS = ["vgbp-lstd", "sarsa", "q-learning", "mlac", "vgbp-td", "vgbp-llr"]
PLANS = {
    "pendulum-swingup": dict(
        trials=100,
        named=["setup", "setup-predicted", "friction", "gearbox", "delay", "fd-velocity",
               "faults", "noise"],
        scans=["friction=0,0.0005,0.001,0.002,0.004", "delay=0,1,2,3",
               "noise=0:0,0.002:0.05,0.005:0.1,0.01:0.2,0.02:0.4"],
    ),
    "arm-regulator": dict(
        trials=80,
        named=["setup", "friction", "backlash", "quantisation", "fd-velocity", "faults", "delay"],
        scans=["friction=1x,1.5x,2x,3x", "delay=0,1,2",
               "noise=0:0:0:0,0.005:0.02:0.005:0.02,0.01:0.05:0.01:0.05,0.02:0.1:0.02:0.1"],
    ),
}  # fmt: skip
RELEARN_ON = ["setup", "setup-predicted", "delay"]

PREDICTOR_PLAN = dict(task="pendulum-swingup", agents=["vgbp-lstd"], variants=["setup", "delay"])

AC_AGENTS = ["vac-lstd", "nac-lstd", "sac", "vac-td", "nac-td"]
AC_PLAN = dict(task="pendulum-swingup", variants=["setup"])
"""Chapter 4's agents: nominal and the real ``setup`` twin (its one-step delay included, no
predictor), as the thesis ran VAC and NAC on the setup (4-2-5, 4-3-1)."""

RUN_ORDER = [
    "vgbp-lstd", "vac-lstd+ac", "nac-lstd+ac", "vgbp-lstd+predictor", "sarsa", "q-learning",
    "mlac", "sac+ac", "vgbp-td", "vgbp-llr", "vac-td+ac", "nac-td+ac",
]  # fmt: skip
"""The order protocols run in: what the claims need first, the expensive last."""

PREVIOUS = "8fd7f86"
"""The commit of the previous document (VGBP agents only; 10 pendulum, 5 arm repetitions)."""
PREVIOUS_VERDICTS = {
    "setup-speed": "differs (9 s vs 48 s, ratio 3.47)",
    "delay": "reproduced (ratio 3.53)",
    "setup-predicted": "differs (39 s vs 48 s, ratio 2.67)",
    "transfer": "consistent (ratio 2.71)",
    "arm": "reproduced (relearn ratio 7.55, transfer ratio 3.00)",
    "ac": "not measured (no actor-critic agents)",
}
"""Key → verdict and number in ``PREVIOUS``'s document (the predictor rows are new)."""


def protocol_dirs(out: Path, task: str) -> dict[str, tuple[str, Path]]:
    """Every protocol of a task: key → (group, folder)."""
    dirs = {a: ("main", out / task / a) for a in AGENTS}
    if task == PREDICTOR_PLAN["task"]:
        for a in PREDICTOR_PLAN["agents"]:
            dirs[f"{a}+predictor"] = ("predictor", out / f"{task}+predictor" / a)
    if task == AC_PLAN["task"]:
        for a in AC_AGENTS:
            dirs[f"{a}+ac"] = ("ac", out / f"{task}+ac" / a)
    return dirs


def make_plan(task: str, key: str, args: argparse.Namespace) -> MismatchPlan:
    plan_args = PLANS[task]
    trials = args.trials or plan_args["trials"]
    reps = args.arm_reps if task == "arm-regulator" else args.reps
    agent, _, group = key.partition("+")
    if group == "predictor":
        return MismatchPlan(
            task, [agent], reps, trials, [EvalVariant(v) for v in PREDICTOR_PLAN["variants"]],
            eval_trials=4, relearn=True, seed=args.seed, workers=args.workers,
            overrides={"predictor": "model"},
        )  # fmt: skip
    if group == "ac":
        return MismatchPlan(
            task, [agent], args.ac_reps or reps, args.trials or args.ac_trials,
            [EvalVariant(v) for v in AC_PLAN["variants"]], eval_trials=4, relearn=True,
            seed=args.seed, workers=args.workers,
        )  # fmt: skip
    variants = [EvalVariant(n) for n in plan_args["named"]]
    for scan in plan_args["scans"]:
        variants += parse_scan(scan)
    return MismatchPlan(
        task, [agent], reps, trials, variants, eval_trials=4, relearn=True,
        relearn_only=RELEARN_ON, seed=args.seed, workers=args.workers,
    )  # fmt: skip


def load_rows(path: Path) -> list[dict]:
    """``mismatch.csv`` rows with numbers as floats; relearn columns only where measured."""
    rows = []
    with open(path) as f:
        for r in csv.DictReader(f):
            row: dict = {}
            for c in TABLE_COLUMNS:
                v = r.get(c, "")
                if c.startswith("relearn") and v == "":
                    continue
                if c in ("agent", "variant", "effect", "task", "rep", "seed"):
                    row[c] = v
                else:
                    row[c] = float(v) if v not in ("", "nan") else math.nan
            rows.append(row)
    return rows


def finished_reps(folder: Path) -> int:
    """Repetitions aggregated in a protocol's nominal learning run."""
    import json

    agent = folder.name
    path = folder / agent / "train" / "summary.json"
    if not path.is_file():
        return 0
    summary = json.loads(path.read_text())
    return len(summary.get("repetitions", [])) or int(summary.get("reps", 0))


def by_key(rows: list[dict]) -> dict[tuple[str, str], dict]:
    return {(r["agent"], r["variant"]): r for r in rows}


def rep_curves(folder: Path, variant: str) -> list[np.ndarray]:
    """Per repetition of a protocol's learning run on ``variant``: (trial, return, success,
    reached_top) as an array of shape (trials, 4)."""
    agent = folder.name
    run = folder / agent / ("train" if variant == "nominal" else f"relearn/{variant}")
    curves = []
    for path in sorted(run.glob("rep-*.csv")):
        if not path.with_suffix(".json").is_file():
            continue  # unfinished
        with open(path) as f:
            rows = list(csv.DictReader(f))
        curves.append(
            np.array(
                [
                    [
                        float(r["trial"]),
                        float(r["return"]),
                        float(r["success"] or 0),
                        float(r.get("reached_top") or 0),
                    ]
                    for r in rows
                ]
            )
        )
    return curves


def _f(row: dict, key: str) -> float:
    return float(row.get(key, math.nan))


def _was(key: str, verdict: str) -> str:
    """The verdict, and the previous one where it is not the same word."""
    old = PREVIOUS_VERDICTS[key]
    if old.split()[0] == verdict.split()[0]:
        return f"{verdict} (as in {PREVIOUS}: {old})"
    return f"**{verdict}** (changed: {PREVIOUS} had {old})"


def verdicts(results: dict[str, dict], folders: dict[str, Path]) -> list[tuple[str, ...]]:
    """(thesis report, measurement, verdict, rule) rows from the tables."""
    rows = []
    p = results.get("pendulum-swingup")
    if p and ("vgbp-lstd", "nominal") in p:
        nom, setup = p[("vgbp-lstd", "nominal")], p[("vgbp-lstd", "setup")]
        t_nom = _f(nom, "relearn_interaction_s_to_90pct")
        t_set = _f(setup, "relearn_interaction_s_to_90pct")
        ratio = _f(setup, "relearn_ratio")
        v = "reproduced" if t_set <= 2.5 * max(t_nom, 1.0) and ratio < 1.5 else "differs"
        rows.append((
            "VGBP-LSTD learns the swing-up on the setup about as fast as in simulation "
            "(1.5 min vs < 1 min, 6-7-1, Fig. 6-4)",
            f"relearning on `setup`: 90 % after {t_set:.0f} s vs {t_nom:.0f} s nominal; final "
            f"return ratio {ratio:.2f}",
            _was("setup-speed", v),
            "setup time ≤ 2.5× nominal and final return within 50 %",
        ))  # fmt: skip
        delay = p[("vgbp-lstd", "delay")]
        v = "reproduced" if _f(delay, "relearn_ratio") > 1.5 else "differs"
        rows.append((
            "VGBP needs the measurement-to-action delay removed to learn its process model: on "
            "the setup the model was used as a predictor, 'needed to learn a proper process "
            "model' (6-7-1)",
            f"relearning with a one-step delay: final return {_f(delay, 'relearn_final'):.0f} "
            f"vs {_f(nom, 'relearn_final'):.0f} nominal (ratio "
            f"{_f(delay, 'relearn_ratio'):.2f})",
            _was("delay", v),
            "delayed final return at least 50 % worse",
        ))  # fmt: skip
        pred = p[("vgbp-lstd", "setup-predicted")]
        t_pred = _f(pred, "relearn_interaction_s_to_90pct")
        ratio_pred = _f(pred, "relearn_ratio")
        v = "reproduced" if t_pred <= 2.5 * max(t_nom, 1.0) and ratio_pred < 1.5 else "differs"
        rows.append((
            "The same claim for the setup as the thesis' agent saw it, delay removed by an "
            "ideal predictor (`setup-predicted`: the twin without its delay)",
            f"relearning on `setup-predicted`: 90 % after {t_pred:.0f} s vs {t_nom:.0f} s "
            f"nominal; final return ratio {ratio_pred:.2f}",
            _was("setup-predicted", v),
            "as above",
        ))  # fmt: skip
        tr = _f(setup, "transfer_ratio")
        v = "consistent" if tr > 1.1 else "transfer works here"
        rows.append((
            "A policy learned in simulation is not what the setup needs: the thesis relearned "
            "on the setup rather than transferring (6-7-1)",
            f"nominal-trained VGBP-LSTD evaluated on `setup`: return ratio {tr:.2f}",
            _was("transfer", v),
            "ratio > 1.1 means the simulated policy loses on the twin",
        ))  # fmt: skip
        q = results.get("pendulum-swingup+predictor")
        if q:
            for variant in ("setup", "delay"):
                with_p, without = q[("vgbp-lstd", variant)], p[("vgbp-lstd", variant)]
                rows.append((
                    f"With the model as predictor VGBP-LSTD learns on `{variant}` about as in "
                    "simulation (6-7-1, 8-2: 30 trials on the setup; C8.3–C8.5)",
                    f"relearned final return on `{variant}` with the predictor "
                    f"{_f(with_p, 'relearn_final'):.0f} (ratio "
                    f"{_f(with_p, 'relearn_ratio'):.2f}), 90 % after "
                    f"{_f(with_p, 'relearn_interaction_s_to_90pct'):.0f} s; without it "
                    f"{_f(without, 'relearn_final'):.0f} (ratio "
                    f"{_f(without, 'relearn_ratio'):.2f}); nominal "
                    f"{_f(nom, 'relearn_final'):.0f}, 90 % after {t_nom:.0f} s",
                    ("reproduced" if _f(with_p, "relearn_ratio") < 1.5 else "differs")
                    + " (new row)",
                    "final return with the predictor within 50 % of nominal",
                ))  # fmt: skip
    a = results.get("arm-regulator")
    if a and ("vgbp-lstd", "nominal") in a:
        nom, setup = a[("vgbp-lstd", "nominal")], a[("vgbp-lstd", "setup")]
        ratio = _f(setup, "relearn_ratio")
        v = "reproduced" if ratio > 1.2 else "differs"
        rows.append((
            "Friction, backlash, coarse and faulty sensors make the goalkeeper much harder "
            "(7-2): the setup experiments were abandoned",
            f"VGBP-LSTD relearning on `setup`: final return {_f(setup, 'relearn_final'):.0f} vs "
            f"{_f(nom, 'relearn_final'):.0f} nominal (ratio {ratio:.2f}); transfer ratio "
            f"{_f(setup, 'transfer_ratio'):.2f}",
            _was("arm", v),
            "setup final return at least 20 % worse",
        ))  # fmt: skip
    else:
        rows.append((
            "Friction, backlash, coarse and faulty sensors make the goalkeeper much harder "
            "(7-2): the setup experiments were abandoned",
            "not rerun in this regeneration (CPU budget)",
            f"not remeasured; {PREVIOUS}: {PREVIOUS_VERDICTS['arm']}",
            "setup final return at least 20 % worse",
        ))  # fmt: skip
    rows += ac_verdicts(results.get("pendulum-swingup+ac", {}), folders)
    return rows


def _m1_m2(r: dict | None) -> tuple[float, float, float, float]:
    """(M1 s, M2, M2 CI low, M2 CI high) of a relearn row."""
    if r is None:
        return (math.nan,) * 4
    return (
        _f(r, "relearn_interaction_s_to_90pct"),
        _f(r, "relearn_final"),
        _f(r, "relearn_ci95_low"),
        _f(r, "relearn_ci95_high"),
    )


def ac_verdicts(ac: dict, folders: dict[str, Path]) -> list[tuple[str, ...]]:
    """C4.12, C4.23–C4.25 (THESIS-AC §10) from the actor-critic protocols (``setup`` twin,
    delay included)."""
    twin = "on `setup` (the real twin, one-step delay included; no predictor)"
    vac = {v: ac.get(("vac-lstd", v)) for v in ("nominal", "setup")}
    nac = {v: ac.get(("nac-lstd", v)) for v in ("nominal", "setup")}
    rows = []

    def successes(agent: str, variant: str) -> tuple[int, int, int]:
        """(repetitions with a successful trial, with the top reached, repetitions)."""
        folder = folders.get(f"{agent}+ac")
        curves = rep_curves(folder, variant) if folder else []
        return (
            sum(bool(c[:, 2].any()) for c in curves),
            sum(bool(c[:, 3].any()) for c in curves),
            len(curves),
        )

    def m1(agent: str, d: dict, variant: str) -> float:
        """M1 in s; infinite where no repetition ever balanced (a flat curve's 90 % time is
        not a convergence time)."""
        return _m1_m2(d[variant])[0] if successes(agent, variant)[0] else math.inf

    if vac["setup"]:
        m1n, m2n, *_ = _m1_m2(vac["nominal"])
        m1s, m2s, *_ = _m1_m2(vac["setup"])
        ratio = m1s / m1n if m1n > 0 else math.nan
        ok_s, top_s, n_s = successes("vac-lstd", "setup")
        ok_n, _, n_n = successes("vac-lstd", "nominal")
        ok = ratio >= 1.5 and ok_s == n_s
        rows.append((
            "C4.12 VAC on the setup needs ≈3 min to converge; in simulation a swing-up is "
            "learned in a third of the time (4-2-5, Fig. 4-7)",
            f"`vac-lstd` {twin}: M1 (90 % after) {m1s:.0f} s vs {m1n:.0f} s nominal, ratio "
            f"{ratio:.2f}; final return {m2s:.0f} vs {m2n:.0f}; repetitions with a successful "
            f"(balanced) trial {ok_s}/{n_s} on `setup` ({top_s}/{n_s} reached the top) vs "
            f"{ok_n}/{n_n} nominal",
            ("reproduced" if ok else "differs") + " (new row)",
            "setup M1 at least 1.5× nominal (the thesis: 3 min vs 1–2 min) and every setup "
            "repetition balances at some trial",
        ))  # fmt: skip
    else:
        rows.append((
            "C4.12 VAC converged 3x slower on the real pendulum (4-2-5)",
            "`vac-lstd` protocol not finished", "not measured", "—",
        ))  # fmt: skip
    if nac["setup"]:
        folder = folders.get("nac-lstd+ac")
        setup_c = rep_curves(folder, "setup") if folder else []
        nom_c = rep_curves(folder, "nominal") if folder else []
        found = [bool(c[:, 2].any()) for c in setup_c]
        top = [bool(c[:, 3].any()) for c in setup_c]

        def spread(curves: list[np.ndarray]) -> float:
            if not curves:
                return math.nan
            n = len(curves[0])
            return float(np.mean([c[2 * n // 3 :, 1].std(ddof=1) for c in curves]))

        s_set, s_nom = spread(setup_c), spread(nom_c)
        trials = len(setup_c[0]) if setup_c else 0
        halves = [sum(found) < len(found), s_set > s_nom]
        rows.append((
            "C4.23 NAC on the setup: more fluctuation, and not every run finds a swing-up "
            "within 7.5 min (4-3-1, Fig. 4-11)",
            f"`nac-lstd` {twin}, {trials} trials: {sum(found)}/{len(found)} repetitions with a "
            f"successful trial (balanced over the last 0.5 s; {sum(top)}/{len(top)} reached the "
            f"top); std of returns over the last third of the trials {s_set:.0f} vs "
            f"{s_nom:.0f} nominal",
            ("reproduced" if all(halves) else "partly" if any(halves) else "differs")
            + " (new row)",
            "not every repetition succeeds within the trials run (the thesis: 150) and the "
            "setup's late-trial spread is larger",
        ))  # fmt: skip
    else:
        rows.append((
            "C4.23 NAC failed to find a swing-up within 7.5 min on the setup (4-3-1)",
            "`nac-lstd` protocol not finished", "not measured", "—",
        ))  # fmt: skip
    if vac["setup"] and nac["setup"]:
        r_v = m1("vac-lstd", vac, "setup") / m1("vac-lstd", vac, "nominal")
        r_n = m1("nac-lstd", nac, "setup") / m1("nac-lstd", nac, "nominal")
        m2v, m2n = _m1_m2(vac["setup"])[1], _m1_m2(nac["setup"])[1]
        ok = r_n > r_v and m2v > m2n
        rows.append((
            "C4.24 NAC suffers more from the setup than VAC; VAC beats NAC on the setup "
            "(4-3-1, 9-1-1)",
            f"{twin}: M1 setup/nominal `nac-lstd` {r_n:.2f} vs `vac-lstd` {r_v:.2f}; final "
            f"return on `setup` `vac-lstd` {m2v:.0f} vs `nac-lstd` {m2n:.0f} (inf: no setup "
            "repetition ever balanced, so no convergence time)",
            ("reproduced" if ok else "differs") + " (new row)",
            "NAC's M1 ratio larger and VAC's setup final return higher",
        ))  # fmt: skip
        parts, ok = [], True
        for name, d in (("vac-lstd", vac), ("nac-lstd", nac)):
            m1n, m2n, lon, hin = _m1_m2(d["nominal"])
            m1s, m2s, los, his = _m1_m2(d["setup"])
            worse = m1(name, d, "setup") > m1(name, d, "nominal") and his < lon
            ok &= worse
            parts.append(
                f"`{name}` M1 {m1s:.0f} s vs {m1n:.0f} s, final {m2s:.0f} ({los:.0f} .. "
                f"{his:.0f}) vs {m2n:.0f} ({lon:.0f} .. {hin:.0f})"
            )
        rows.append((
            "C4.25 VAC and NAC are both much worse on the setup than in simulation (4-4, "
            "9-1-1)",
            f"{twin}: " + "; ".join(parts),
            ("reproduced" if ok else "differs") + " (new row)",
            "M1 larger (never converged where no setup repetition balances) and the "
            "final-return CIs (setup below nominal) not overlapping, for both",
        ))  # fmt: skip
    else:
        rows.append((
            "C4.24, C4.25 VAC beats NAC on the setup; both much worse than in simulation",
            "needs both `vac-lstd` and `nac-lstd`", "not measured", "—",
        ))  # fmt: skip
    return rows


def run_all(args: argparse.Namespace) -> None:
    for task in args.tasks:
        dirs = protocol_dirs(args.out, task)
        for key in sorted(dirs, key=lambda k: RUN_ORDER.index(k)):
            folder = dirs[key][1]
            if key.partition("+")[0] not in args.agents:
                continue
            plan = make_plan(task, key, args)
            folder.mkdir(parents=True, exist_ok=True)
            print(f"{task} {key}: {plan.reps} repetitions of {plan.trials} trials", flush=True)
            run_mismatch(plan, folder, quiet=True)


def commit_of_code(*paths: str) -> str:
    """The short commit of HEAD, or of the last commit that changed ``paths``."""
    command = ["git", "log", "-1", "--format=%h", "HEAD", "--", *paths]
    try:
        out = subprocess.run(command, capture_output=True, text=True, check=True)
        return out.stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def report(args: argparse.Namespace) -> None:
    results: dict[str, dict] = {}
    tables: dict[str, list[dict]] = {}
    counts: dict[str, list[str]] = {}
    missing: list[str] = []
    folders: dict[str, Path] = {}
    for task in args.tasks:
        for key, (group, folder) in protocol_dirs(args.out, task).items():
            name = task if group == "main" else f"{task}+{group}"
            csv_path = folder / "mismatch.csv"
            if not csv_path.is_file():
                missing.append(f"{name}: {key.partition('+')[0]}")
                continue
            rows = load_rows(csv_path)
            plan = make_plan(task, key, args)
            n = finished_reps(folder)
            tables.setdefault(name, []).extend(rows)
            results.setdefault(name, {}).update(by_key(rows))
            counts.setdefault(name, []).append(f"{key.partition('+')[0]} {n}×{plan.trials}")
            folders[key] = folder
    fewest = min((finished_reps(f) for f in folders.values()), default=0)
    docs = Path("docs/results")
    (docs / "figures").mkdir(parents=True, exist_ok=True)
    lines = [
        "# Model mismatch: our measurements beside the thesis' real-setup reports",
        "",
        "Generated by `python scripts/reproduce_mismatch.py` (see its docstring) at commit "
        f"`{commit_of_code()}`; the full per-variant tables are below. *Transfer*: learned "
        "on the nominal model, evaluated greedily on the variant (4 trials per repetition). "
        "*Relearn*: learned from scratch on the variant. Ratios are return / nominal return "
        "(returns are negative, so above 1 is worse). Variants are defined in `tasks/*.toml`.",
        "",
        "**Repetitions.** The protocol's default, and the thesis-power rerun, is "
        "`python scripts/reproduce_mismatch.py --reps 10` (10 repetitions per configuration "
        "on the pendulum, `--arm-reps 5` on the arm, the actor-critics as `--reps`). This "
        "regeneration ran on a shared 2-core machine with fewer, per protocol "
        "(repetitions × learning trials):",
        "",
    ]
    for name, c in counts.items():
        lines.append(f"- `{name}`: " + ", ".join(c))
    if missing:
        lines += [
            "",
            "Not measured in this regeneration (the CPU budget ran out; the same command "
            "continues them): " + "; ".join(missing) + ".",
        ]
    lines += [
        "",
        f"With {fewest} repetitions a 95 % t interval is wide; the verdicts below use the "
        "means and name the previous document's verdict "
        f"(`git show {PREVIOUS}:docs/results/mismatch.md`, 10 repetitions) where it changed.",
        "",
        "**Which twin.** The VGBP and value-based agents relearn on `setup` (the real twin: "
        "friction, gearbox, sensor effects and its one-step measurement-to-action delay), on "
        "`setup-predicted` (the same twin without the delay, a stand-in for an ideal "
        "predictor) and on `delay`. VGBP-LSTD also relearns on `setup` and `delay` with its "
        "learned process model as the predictor (`predictor=model`), as the thesis did on its "
        "setup. The actor-critic agents (C4.12, C4.23–C4.25) ran on `setup` with the delay: "
        "the thesis removed it for VGBP only. Their code is that of commit "
        f"`{commit_of_code('lrsel/agents/actor_critic.py')}` (the last change to "
        "`lrsel/agents/actor_critic.py`) with the task files' defaults.",
        "",
        "| thesis | measured | verdict | rule |",
        "|---|---|---|---|",
    ]
    lines += [f"| {a} | {b} | {c} | {d} |" for a, b, c, d in verdicts(results, folders)]
    titles = {
        "pendulum-swingup+predictor": "pendulum-swingup: VGBP-LSTD with the model predictor",
        "pendulum-swingup+ac": "pendulum-swingup: actor-critic agents on the `setup` twin "
        "(delay included)",
    }
    for name, rows in tables.items():
        task = name.partition("+")[0]
        out = args.out / name
        out.mkdir(parents=True, exist_ok=True)
        plan = MismatchPlan(task, sorted({r["agent"] for r in rows}), 0, 0, eval_trials=4)
        write_tables(rows, out, plan)
        text = (out / "mismatch.md").read_text().splitlines()
        lines += ["", f"## {titles.get(name, name)}", ""]
        lines += ["Repetitions × learning trials: " + ", ".join(counts[name]) + "."]
        lines += text[3:]
        for png in plot_scans(rows, out, task):
            target = docs / "figures" / f"mismatch_{task}_{png.name}"
            target.write_bytes(png.read_bytes())
            lines += ["", f"![{png.stem}](figures/{target.name})"]
    if "arm-regulator" not in tables:
        lines += [
            "",
            "## arm-regulator",
            "",
            "Not rerun in this regeneration (CPU budget). The previous tables and figures "
            f"(VGBP agents, 5 repetitions of 80 trials) are in `git show {PREVIOUS}:"
            "docs/results/mismatch.md`; rerun with `python scripts/reproduce_mismatch.py "
            "--tasks arm-regulator`. Its figures below are those files, from that run.",
        ]
        for png in sorted((docs / "figures").glob("mismatch_arm-regulator_scan_*.png")):
            lines += ["", f"![{png.stem} ({PREVIOUS}, 5 repetitions)](figures/{png.name})"]
    (docs / "mismatch.md").write_text("\n".join(lines) + "\n")
    print(f"wrote {docs / 'mismatch.md'}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reps", type=int, default=10)
    parser.add_argument("--arm-reps", type=int, default=5)
    parser.add_argument("--ac-reps", type=int, default=None, help="default: --reps")
    parser.add_argument(
        "--ac-trials", type=int, default=100, help="actor-critic learning trials (5 min)"
    )
    parser.add_argument("--workers", type=int, default=None)
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--out", type=Path, default=Path("runs/reproduce_mismatch"))
    parser.add_argument("--tasks", nargs="*", default=list(PLANS))
    parser.add_argument("--agents", nargs="*", default=AGENTS + AC_AGENTS)
    parser.add_argument("--trials", type=int, help="override the learning trials (smoke tests)")
    parser.add_argument(
        "--report-only", action="store_true", help="write the document from finished protocols"
    )
    args = parser.parse_args()
    if not args.report_only:
        run_all(args)
    report(args)


if __name__ == "__main__":
    main()
