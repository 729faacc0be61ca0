"""Reproduce the VGBP results of thesis chapters 6 and 7 and write docs/results/vgbp.md.

Four sweeps (``lrsel.sweep``, the Python form of ``lrsel sweep``; resumable: finished
repetitions are kept, an interrupted sweep continues where it stopped):
  pendulum_critics: VGBP-LSTD, VGBP-LLR, VGBP-TD (200 trials, Figure 6-2);
  pendulum_A0:      A0 = qI, q in 1e-3 .. 10 (Figure 7-2; q = 0.5 is VGBP-LSTD above);
  pendulum_lambda:  lambda in {0, 0.6, 0.85} (Figures 7-3, 7-4; 0.3 is VGBP-LSTD above);
  arm:              VGBP-LSTD, first-order and next-state action forms (>= 100 blocks,
                    Figure 6-6).

    python scripts/reproduce_vgbp.py [--reps 20] [--workers N] [--out runs/reproduce_vgbp]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from lrsel.analysis import read_repetitions
from lrsel.plotting import plot_runs
from lrsel.records import write_json
from lrsel.sweep import Sweep, run_sweep

PEND, ARM = "pendulum-swingup", "arm-regulator"
Q_VALUES = ("0.001", "0.01", "0.1", "1", "10")
LAMBDAS = ("0", "0.6", "0.85")


def sweeps(pend_trials: int, arm_trials: int, reps: int, sweep_reps: int, arm_reps: int, seed: int):
    """The four sweeps and, per sweep, its studies: name → point folder (relative)."""
    critics = ("vgbp-lstd", "vgbp-llr", "vgbp-td")
    return {
        "pendulum_critics": (
            Sweep(PEND, critics, reps=reps, trials=pend_trials, seed=seed),
            {f"pendulum_{a}": f"{a}/default" for a in critics},
        ),
        "pendulum_A0": (
            Sweep(PEND, ("vgbp-lstd",), grid={"q": Q_VALUES}, reps=sweep_reps,
                  trials=pend_trials, seed=seed),
            {f"pendulum_q{q}": f"vgbp-lstd/q={q}" for q in Q_VALUES},
        ),
        "pendulum_lambda": (
            Sweep(PEND, ("vgbp-lstd",), grid={"lam": LAMBDAS}, reps=sweep_reps,
                  trials=pend_trials, seed=seed),
            {f"pendulum_lam{lam}": f"vgbp-lstd/lam={lam}" for lam in LAMBDAS},
        ),
        "arm": (
            Sweep(ARM, ("vgbp-lstd",), grid={"action_form": ("first_order", "next_state")},
                  reps=arm_reps, trials=arm_trials, seed=seed),
            {"arm_vgbp-lstd": "vgbp-lstd/action_form=first_order",
             "arm_vgbp-lstd_next-state": "vgbp-lstd/action_form=next_state"},
        ),
    }  # fmt: skip


def metrics(run_dir: Path) -> dict:
    """Extra figures of one study from its per-repetition CSVs."""
    reps = read_repetitions(run_dir)
    ret = reps["return"]
    tail = max(1, int(round(0.1 * ret.shape[1])))
    summary = json.loads((run_dir / "summary.json").read_text())
    return {
        **summary,
        "early_return": float(ret[:, :10].mean()),
        "final_terminated": float(reps["terminated"][:, -tail:].mean()),
        "final_min_return": float(ret[:, -tail:].min()),
    }


def fmt_s(x: float) -> str:
    return f"{x:.0f} s ({x / 60:.1f} min)"


CMD = "python scripts/reproduce_vgbp.py"


def claims(m: dict[str, dict]) -> list[tuple[str, str, str, str]]:
    """(thesis claim, our measurement, verdict, how measured) rows; verdicts follow from
    the numbers by the stated rule."""
    rows = []

    def have(*names: str) -> bool:
        return all(n in m for n in names)

    if have("pendulum_vgbp-lstd"):
        t = m["pendulum_vgbp-lstd"]["interaction_s_to_90pct"]
        rows.append((
            "VGBP-LSTD learns the swing-up in under one minute of interaction (6-7-1)",
            f"90 % of its learning after {fmt_s(t)}; final return "
            f"{m['pendulum_vgbp-lstd']['final_return']:.0f}",
            "reproduced" if t < 60 else "differs", "pendulum_vgbp-lstd",
        ))  # fmt: skip
    if have("pendulum_vgbp-llr"):
        t = m["pendulum_vgbp-llr"]["interaction_s_to_90pct"]
        rows.append((
            "VGBP-LLR converges in about 3 minutes (6-7-1)",
            f"90 % of its learning after {fmt_s(t)}; final return "
            f"{m['pendulum_vgbp-llr']['final_return']:.0f}",
            "reproduced" if 90 <= t <= 300 else "differs", "pendulum_vgbp-llr",
        ))  # fmt: skip
    if have("pendulum_vgbp-lstd", "pendulum_vgbp-llr"):
        a, b = m["pendulum_vgbp-lstd"], m["pendulum_vgbp-llr"]
        ok = (
            a["final_return"] > b["final_return"]
            and a["interaction_s_to_90pct"] < b["interaction_s_to_90pct"]
        )
        rows.append((
            "With an LSTD critic VGBP learns faster and finds a better policy than with LLR"
            " (6-7-1)",
            f"final {a['final_return']:.0f} vs {b['final_return']:.0f}; 90 % after "
            f"{a['interaction_s_to_90pct']:.0f} s vs {b['interaction_s_to_90pct']:.0f} s",
            "reproduced" if ok else "differs", "pendulum_vgbp-lstd, pendulum_vgbp-llr",
        ))  # fmt: skip
    if have("pendulum_q0.001", "pendulum_vgbp-lstd"):
        a, b = m["pendulum_q0.001"], m["pendulum_vgbp-lstd"]
        ok = a["final_return"] < b["final_return"] and a["final_success_rate"] < 0.5 * max(
            b["final_success_rate"], 1e-9
        )
        rows.append((
            "A0 = 1e-3 I overfits and the agent does not learn the swing-up (7-1-1, Fig. 7-1a)",
            f"final return {a['final_return']:.0f} (q=0.5: {b['final_return']:.0f}); success "
            f"{100 * a['final_success_rate']:.0f} % (q=0.5: {100 * b['final_success_rate']:.0f} %)",
            "reproduced" if ok else "differs", "pendulum_q0.001",
        ))  # fmt: skip
    if have("pendulum_q10", "pendulum_vgbp-lstd"):
        a, b = m["pendulum_q10"], m["pendulum_vgbp-lstd"]
        ok = (
            a["interaction_s_to_90pct"] > b["interaction_s_to_90pct"]
            or a["early_return"] < b["early_return"]
        )
        rows.append((
            "A too large A0 learns slowly (7-1-1, Fig. 7-2)",
            f"q=10: mean return over the first 10 trials {a['early_return']:.0f} "
            f"(q=0.5: {b['early_return']:.0f}); 90 % after {a['interaction_s_to_90pct']:.0f} s "
            f"(q=0.5: {b['interaction_s_to_90pct']:.0f} s)",
            "reproduced" if ok else "differs", "pendulum_q10",
        ))  # fmt: skip
    lams = ["pendulum_lam0", "pendulum_vgbp-lstd", "pendulum_lam0.6", "pendulum_lam0.85"]
    if have(*lams):
        finals = [m[n]["final_return"] for n in lams]
        early = [m[n]["early_return"] for n in lams]
        names = ["0", "0.3", "0.6", "0.85"]
        b = int(np.argmax(finals))
        lo_best = m[lams[b]]["final_return_ci95"][0]
        hi_03 = m[lams[1]]["final_return_ci95"][1]
        if b == 1:
            verdict = "reproduced"
        elif hi_03 >= lo_best:
            verdict = f"reproduced within the 95 % CI (λ = {names[b]} ties)"
        else:
            verdict = f"differs (best λ = {names[b]})"
        rows.append((
            "λ ≈ 0.3 is the best trace decay (7-1-2, Fig. 7-3)",
            "final returns for λ = 0, 0.3, 0.6, 0.85: " + ", ".join(f"{f:.0f}" for f in finals),
            verdict, "pendulum_lam*",
        ))  # fmt: skip
        rows.append((
            "A higher λ learns faster at first (7-1-2)",
            "mean return over the first 10 trials: " + ", ".join(f"{e:.0f}" for e in early),
            "reproduced" if np.all(np.diff(early) > 0)
            else "partly (not monotonic in λ)" if early[3] > early[0] else "differs",
            "pendulum_lam*",
        ))  # fmt: skip
        rows.append((
            "λ = 0.85 lowers the final performance (7-1-2)",
            f"final {finals[3]:.0f} vs {finals[1]:.0f} at λ = 0.3",
            "reproduced" if finals[3] < finals[1] else "differs", "pendulum_lam0.85",
        ))  # fmt: skip
    if have("arm_vgbp-lstd"):
        a = m["arm_vgbp-lstd"]
        rows.append((
            "VGBP steers the arm close to its centre position (6-7-4, Fig. 6-7)",
            f"both joints within 0.1 rad at the end in {100 * a['final_success_rate']:.0f} % of "
            f"the final trials; final block return {a['final_return']:.0f}",
            "reproduced" if a["final_success_rate"] >= 0.5 else "differs", "arm_vgbp-lstd",
        ))  # fmt: skip
        rows.append((
            "VGBP occasionally steers the arm out of the feasible region (6-7-4)",
            f"{100 * a['final_terminated']:.1f} % of the final trials terminate; worst final "
            f"return {a['final_min_return']:.0f}",
            "reproduced" if a["final_terminated"] > 0 else "differs (never leaves)",
            "arm_vgbp-lstd",
        ))  # fmt: skip
    if have("arm_vgbp-lstd", "arm_vgbp-lstd_next-state"):
        a, b = m["arm_vgbp-lstd"], m["arm_vgbp-lstd_next-state"]
        rows.append((
            "The first-order action overshoots near the centre; maximising over the predicted "
            "next state removes it (7-2-3, Fig. 7-5)",
            f"final return first-order {a['final_return']:.0f}, "
            f"next-state {b['final_return']:.0f}; success "
            f"{100 * a['final_success_rate']:.0f} % vs {100 * b['final_success_rate']:.0f} %",
            "reproduced" if b["final_return_ci95"][0] > a["final_return_ci95"][1]
            else "not significant (95 % CIs overlap)" if b["final_return"] > a["final_return"]
            else "differs",
            "arm_vgbp-lstd, arm_vgbp-lstd_next-state",
        ))  # fmt: skip
    return rows


def write_report(m: dict[str, dict], path: Path) -> None:
    lines = [
        "# VGBP: our measurements beside the thesis' claims",
        "",
        f"Generated by `{CMD}` (runs under `runs/reproduce_vgbp/`; repetitions per study in",
        "the last table).",
        "Learning speed is the interaction time until the mean curve has come 90 % of the way",
        "from its first-trial value to its final value (mean of the last 10 % of trials).",
        "",
        "| thesis claim | measured | verdict | study |",
        "|---|---|---|---|",
    ]
    lines += [f"| {c} | {v} | {d} | `{s}` |" for c, v, d, s in claims(m)]
    lines += ["", "## All studies", "",
              "| study | reps × trials | final return (95 % CI) | 90 % after | success |",
              "|---|---|---|---|---|"]  # fmt: skip
    for name, x in m.items():
        lo, hi = x["final_return_ci95"]
        lines.append(
            f"| `{name}` | {x['reps']} × {x['trials']} | {x['final_return']:.0f} "
            f"({lo:.0f} .. {hi:.0f}) | {fmt_s(x['interaction_s_to_90pct'])} | "
            f"{100 * x['final_success_rate']:.0f} % |"
        )
    lines += ["", "Figures: `docs/results/figures/vgbp_*.png`.", ""]
    path.write_text("\n".join(lines))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reps", type=int, default=20, help="repetitions of the main studies")
    parser.add_argument("--sweep-reps", type=int, default=20, help="repetitions per A0/λ value")
    parser.add_argument("--arm-reps", type=int, default=20, help="repetitions of the arm studies")
    parser.add_argument("--pendulum-trials", type=int, default=200)
    parser.add_argument("--arm-blocks", type=int, default=100, help="blocks of four arm trials")
    parser.add_argument("--workers", type=int, default=None)
    parser.add_argument("--seed", type=int, default=2024)
    parser.add_argument("--out", type=Path, default=Path("runs/reproduce_vgbp"))
    parser.add_argument(
        "--only", nargs="*", help="run only these sweeps (pendulum_critics, pendulum_A0, "
        "pendulum_lambda, arm)",
    )  # fmt: skip
    args = parser.parse_args()
    folders: dict[str, Path] = {}
    plan = sweeps(
        args.pendulum_trials,
        4 * args.arm_blocks,
        args.reps,
        args.sweep_reps,
        args.arm_reps,
        args.seed,
    )
    for name, (sweep, studies) in plan.items():
        if args.only and name not in args.only:
            continue
        root = args.out / name
        print(f"== {name}: {len(studies)} studies", flush=True)
        run_sweep(sweep, root, workers=args.workers, progress=True)
        folders |= {study: root / folder for study, folder in studies.items()}
    figures = Path("docs/results/figures")
    figures.mkdir(parents=True, exist_ok=True)
    groups = {
        "vgbp_pendulum.png": (
            ["pendulum_vgbp-lstd", "pendulum_vgbp-llr", "pendulum_vgbp-td"], None
        ),
        "vgbp_pendulum_A0.png": (
            ["pendulum_q0.001", "pendulum_q0.01", "pendulum_q0.1", "pendulum_vgbp-lstd",
             "pendulum_q1", "pendulum_q10"],
            ["q=0.001", "q=0.01", "q=0.1", "q=0.5", "q=1", "q=10"],
        ),
        "vgbp_pendulum_lambda.png": (
            ["pendulum_lam0", "pendulum_vgbp-lstd", "pendulum_lam0.6", "pendulum_lam0.85"],
            ["λ=0", "λ=0.3", "λ=0.6", "λ=0.85"],
        ),
        "vgbp_arm.png": (
            ["arm_vgbp-lstd", "arm_vgbp-lstd_next-state"], ["first-order", "next-state"]
        ),
    }  # fmt: skip
    for fig, (names, labels) in groups.items():
        dirs = [folders[n] for n in names if n in folders]
        if len(dirs) == len(names):
            plot_runs(dirs, figures / fig, labels)
            print(f"wrote {figures / fig}")
    measured = {n: metrics(folder) for n, folder in folders.items()}
    write_json(args.out / "results.json", measured)  # strict JSON: null, never NaN
    report = Path("docs/results/vgbp.md")
    write_report(measured, report)
    print(f"wrote {report}")


if __name__ == "__main__":
    main()
