"""Run the model-mismatch protocol for the VGBP agents and write docs/results/mismatch.md.

Per task: learn on the nominal model, evaluate greedily on the ``setup`` twin, on
single-effect variants and on friction, delay and sensor-noise scans (transfer), and learn
again from scratch on the setup twin and with a one-step delay (relearn), for VGBP-LSTD,
VGBP-LLR and VGBP-TD. On the pendulum, VGBP-LSTD once more with the model predictor
(``predictor=model``: it acts on the state predicted over the twin's declared delay, as the
thesis' agent did on its setup, 6-7-1), relearning on ``setup`` and ``delay``.

    python scripts/reproduce_mismatch.py [--reps 10] [--workers N] [--out runs/reproduce_mismatch]
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

from lrsel.mismatch import EvalVariant, MismatchPlan, parse_scan, run_mismatch

AGENTS = ["vgbp-lstd", "vgbp-llr", "vgbp-td"]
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


PREDICTOR_PLAN = dict(task="pendulum-swingup", agents=["vgbp-lstd"], variants=["setup", "delay"])


def read(path: Path) -> dict[tuple[str, str], dict]:
    with open(path) as f:
        return {(r["agent"], r["variant"]): r for r in csv.DictReader(f)}


def verdicts(results: dict[str, dict]) -> list[tuple[str, str, str, str]]:
    """(thesis report, measurement, verdict, rule) rows from the two tasks' tables."""
    rows = []
    p = results.get("pendulum-swingup")
    if p:
        nom, setup = p[("vgbp-lstd", "nominal")], p[("vgbp-lstd", "setup")]
        t_nom = float(nom["relearn_interaction_s_to_90pct"])
        t_set = float(setup["relearn_interaction_s_to_90pct"])
        ratio = float(setup["relearn_ratio"])
        rows.append((
            "VGBP-LSTD learns the swing-up on the setup about as fast as in simulation "
            "(1.5 min vs < 1 min, 6-7-1, Fig. 6-4)",
            f"relearning on `setup`: 90 % after {t_set:.0f} s vs {t_nom:.0f} s nominal; final "
            f"return ratio {ratio:.2f}",
            "reproduced" if t_set <= 2.5 * max(t_nom, 1.0) and ratio < 1.5 else "differs",
            "setup time ≤ 2.5× nominal and final return within 50 %",
        ))  # fmt: skip
        delay = p[("vgbp-lstd", "delay")]
        rows.append((
            "VGBP needs the measurement-to-action delay removed to learn its process model: on "
            "the setup the model was used as a predictor, 'needed to learn a proper process "
            "model' (6-7-1)",
            f"relearning with a one-step delay: final return {float(delay['relearn_final']):.0f} "
            f"vs {float(nom['relearn_final']):.0f} nominal (ratio "
            f"{float(delay['relearn_ratio']):.2f})",
            "reproduced" if float(delay["relearn_ratio"]) > 1.5 else "differs",
            "delayed final return at least 50 % worse",
        ))  # fmt: skip
        pred = p[("vgbp-lstd", "setup-predicted")]
        t_pred = float(pred["relearn_interaction_s_to_90pct"])
        ratio_pred = float(pred["relearn_ratio"])
        rows.append((
            "The same claim for the setup as the thesis' agent saw it, delay removed by the "
            "model-based predictor",
            f"relearning on `setup-predicted`: 90 % after {t_pred:.0f} s vs {t_nom:.0f} s "
            f"nominal; final return ratio {ratio_pred:.2f}",
            "reproduced" if t_pred <= 2.5 * max(t_nom, 1.0) and ratio_pred < 1.5 else "differs",
            "as above",
        ))  # fmt: skip
        tr = float(setup["transfer_ratio"])
        rows.append((
            "A policy learned in simulation is not what the setup needs: the thesis relearned "
            "on the setup rather than transferring (6-7-1)",
            f"nominal-trained VGBP-LSTD evaluated on `setup`: return ratio {tr:.2f}",
            "consistent" if tr > 1.1 else "transfer works here",
            "ratio > 1.1 means the simulated policy loses on the twin",
        ))  # fmt: skip
    q = results.get("pendulum-swingup+predictor")
    if p and q:
        nom = p[("vgbp-lstd", "nominal")]
        for variant in ("setup", "delay"):
            with_p, without = q[("vgbp-lstd", variant)], p[("vgbp-lstd", variant)]
            t_nom = float(nom["relearn_interaction_s_to_90pct"])
            rows.append((
                f"With the model as predictor VGBP-LSTD learns on `{variant}` about as in "
                "simulation (6-7-1, 8-2: 30 trials on the setup)",
                f"relearned final return on `{variant}` with the predictor "
                f"{float(with_p['relearn_final']):.0f} "
                f"(ratio {float(with_p['relearn_ratio']):.2f}), "
                f"90 % after {float(with_p['relearn_interaction_s_to_90pct']):.0f} s; without it "
                f"{float(without['relearn_final']):.0f} (ratio "
                f"{float(without['relearn_ratio']):.2f}); nominal {float(nom['relearn_final']):.0f}"
                f", 90 % after {t_nom:.0f} s",
                "reproduced" if float(with_p["relearn_ratio"]) < 1.5 else "differs",
                "final return with the predictor within 50 % of nominal",
            ))  # fmt: skip
    a = results.get("arm-regulator")
    if a:
        nom, setup = a[("vgbp-lstd", "nominal")], a[("vgbp-lstd", "setup")]
        ratio = float(setup["relearn_ratio"])
        rows.append((
            "Friction, backlash, coarse and faulty sensors make the goalkeeper much harder "
            "(7-2): the setup experiments were abandoned",
            f"VGBP-LSTD relearning on `setup`: final return {float(setup['relearn_final']):.0f} vs "
            f"{float(nom['relearn_final']):.0f} nominal (ratio {ratio:.2f}); transfer ratio "
            f"{float(setup['transfer_ratio']):.2f}",
            "reproduced" if ratio > 1.2 else "differs",
            "setup final return at least 20 % worse",
        ))  # fmt: skip
    rows.append((
        "VAC converged 3x slower on the real pendulum; NAC failed within 7.5 min (4-2-5, 4-3-1)",
        "the actor-critic agents are not implemented yet",
        "not measured", "—",
    ))  # fmt: skip
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reps", type=int, default=10)
    parser.add_argument("--arm-reps", type=int, default=5)
    parser.add_argument("--workers", type=int, default=None)
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--out", type=Path, default=Path("runs/reproduce_mismatch"))
    parser.add_argument("--tasks", nargs="*", default=list(PLANS))
    parser.add_argument("--trials", type=int, help="override the learning trials (smoke tests)")
    args = parser.parse_args()
    results = {}
    for task in args.tasks:
        plan_args = PLANS[task]
        out = args.out / task
        if not (out / "mismatch.csv").is_file():
            variants = [EvalVariant(n) for n in plan_args["named"]]
            for scan in plan_args["scans"]:
                variants += parse_scan(scan)
            plan = MismatchPlan(
                task, AGENTS, args.arm_reps if task == "arm-regulator" else args.reps,
                args.trials or plan_args["trials"], variants, eval_trials=4, relearn=True,
                relearn_only=["setup", "setup-predicted", "delay"], seed=args.seed,
                workers=args.workers,
            )  # fmt: skip
            out.mkdir(parents=True, exist_ok=True)
            run_mismatch(plan, out)
        results[task] = read(out / "mismatch.csv")
        if task == PREDICTOR_PLAN["task"]:
            out = args.out / f"{task}+predictor"
            if not (out / "mismatch.csv").is_file():
                plan = MismatchPlan(
                    task, PREDICTOR_PLAN["agents"], args.reps, args.trials or plan_args["trials"],
                    [EvalVariant(v) for v in PREDICTOR_PLAN["variants"]], eval_trials=4,
                    relearn=True, seed=args.seed, workers=args.workers,
                    overrides={"predictor": "model"},
                )  # fmt: skip
                out.mkdir(parents=True, exist_ok=True)
                run_mismatch(plan, out)
            results[f"{task}+predictor"] = read(out / "mismatch.csv")
    docs = Path("docs/results")
    docs.mkdir(parents=True, exist_ok=True)
    lines = [
        "# Model mismatch: our measurements beside the thesis' real-setup reports",
        "",
        "Generated by `python scripts/reproduce_mismatch.py`; the full per-variant tables are",
        "below. *Transfer*: learned on the nominal model, evaluated greedily on the variant.",
        "*Relearn*: learned from scratch on the variant. Ratios are return / nominal return",
        "(returns are negative, so above 1 is worse). Variants are defined in `tasks/*.toml`.",
        "",
        "| thesis | measured | verdict | rule |",
        "|---|---|---|---|",
    ]
    lines += [f"| {a} | {b} | {c} | {d} |" for a, b, c, d in verdicts(results)]
    for task in results:
        title = task.replace("+predictor", ": VGBP-LSTD with the model predictor")
        lines += ["", f"## {title}", ""]
        text = (args.out / task / "mismatch.md").read_text().splitlines()
        lines += text[2:]
        for png in sorted((args.out / task).glob("scan_*.png")):
            target = docs / "figures" / f"mismatch_{task}_{png.name}"
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(png.read_bytes())
            lines += ["", f"![{png.stem}](figures/{target.name})"]
    (docs / "mismatch.md").write_text("\n".join(lines) + "\n")
    print(f"wrote {docs / 'mismatch.md'}")


if __name__ == "__main__":
    main()
