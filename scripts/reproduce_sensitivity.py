"""Parameter sensitivity and tuning effort of every registered agent on the pendulum.

The results are written to docs/results/sensitivity.md.

One one-at-a-time sweep per agent (``lrsel.sweep``; the thesis' design: each parameter varied
alone around the task file's tuned values) over the parameters the thesis studied (section
8-1; Figures 4-5, 7-2, 7-3): VGBP: A₀ = qI, λ, σ, the process model's K and W (its velocity
weight); VAC/NAC: α_a, λ, η_c, η_F (VAC), q; MLAC: the actor and critic learning rates and λ;
Sarsa: α and λ. An agent that is not registered is left out (listed in the document); a key
it does not declare is dropped. Then ``lrsel.sensitivity`` on all sweeps.

Resumable (finished repetitions are kept). Budget: about 20 CPU-minutes on the shared
machine for VGBP-LSTD with the defaults below (18 points × 5 repetitions × 60 trials).

    python scripts/reproduce_sensitivity.py [--reps 5] [--trials 60] [--agents a,b]
"""

from __future__ import annotations

import argparse
import csv
import json
import shutil
from pathlib import Path

from lrsel.agents import AGENTS, agent_class
from lrsel.errors import UserError
from lrsel.sensitivity import most_sensitive, sensitivity_report
from lrsel.sweep import Sweep, run_sweep

PEND = "pendulum-swingup"
VGBP = {
    "q": ("0.001", "0.01", "0.1", "0.5", "1", "10"),
    "lam": ("0", "0.3", "0.6", "0.85"),
    "sigma": ("0.25", "0.5", "1", "2"),
    "model_k": ("10", "20", "30", "50"),
    "model_scaling": ("[1,0.05,1]", "[1,0.1,1]", "[1,0.2,1]", "[1,0.5,1]"),
}
ACTOR_CRITIC = {
    "alpha_a": ("0.03", "0.1", "0.3", "1"),
    "lam": ("0", "0.3", "0.6", "0.85"),
    "eta_c": ("0.9", "0.95", "0.99", "1"),
    "eta_F": ("0.5", "0.8", "0.9", "0.99"),
    "q": ("0.0001", "0.001", "0.01"),
}
GRIDS = {
    "vgbp-lstd": VGBP,
    "vac-lstd": ACTOR_CRITIC,
    "nac-lstd": ACTOR_CRITIC,
    "mlac": {
        "actor_alpha": ("0.01", "0.04", "0.1", "0.3"),
        "alpha": ("0.03", "0.1", "0.3"),
        "lam": ("0", "0.3", "0.65", "0.9"),
    },
    "sarsa": {"alpha": ("0.1", "0.25", "0.5", "1"), "lam": ("0", "0.5", "0.85", "0.95")},
}
SYMBOLS = {
    "q": "A₀ = qI", "lam": "λ", "sigma": "σ", "model_k": "K (model)",
    "model_scaling": "W (model)", "alpha_a": "α_a", "eta_c": "η_c", "eta_F": "η_F",
    "actor_alpha": "α_a", "alpha": "α (critic)",
}  # fmt: skip


def agent_sweep(agent: str, reps: int, trials: int, seed: int) -> Sweep:
    """The one-at-a-time sweep of ``agent`` over the grid keys it declares."""
    declared = agent_class(agent).params
    grid = {k: v for k, v in GRIDS[agent].items() if k in declared}
    return Sweep(
        PEND, (agent,), grid=grid, design="one-at-a-time", reps=reps, trials=trials, seed=seed
    )


def trial_seconds(root: Path, efforts: list[dict]) -> float:
    """Sum of the ``wall_s`` of every trial of every repetition of the sweeps."""
    total = 0.0
    for e in efforts:
        for path in Path(e["sweep"]).glob("*/*/rep-[0-9][0-9][0-9].csv"):
            with open(path) as f:
                total += sum(float(row["wall_s"]) for row in csv.DictReader(f))
    return total


def ranking(efforts: list[dict]) -> list[str]:
    """Which agent needs the least tuning: the agents ordered by the share of their grid
    within 90 % of their own best score, with the largest one-at-a-time loss beside it."""
    if len(efforts) < 2:
        return []
    ordered = sorted(efforts, key=lambda e: -e["share_within_90pct"])
    parts = []
    for e in ordered:
        oat, worst = e["one_at_a_time"], most_sensitive(e)
        tail = (
            f", largest loss {oat[worst]['loss_range']:.2f} ({SYMBOLS.get(worst, worst)})"
            if worst
            else ""
        )
        parts.append(f"{e['study']} {100 * e['share_within_90pct']:.0f} %{tail}")
    return [
        "- **Least tuning first** (share of the swept points within 90 % of the agent's own "
        "best score; the grids differ in size and span, listed above, so compare the shares "
        "with that in mind): " + "; ".join(parts) + ".",
    ]


def findings(efforts: list[dict]) -> list[str]:
    """Rule-based sentences from the numbers: per study, the parameters ranked by the score
    lost over their range, and the thesis' section 8-1 claims checked against the ranking."""
    out = []
    for e in efforts:
        oat = e["one_at_a_time"]
        ranked = sorted(oat, key=lambda k: -oat[k]["loss_range"])
        parts = [
            f"{SYMBOLS.get(k, k)} {oat[k]['loss_range']:.2f} (worst at {oat[k]['worst_value']}, "
            f"best at {oat[k]['best_value']})"
            for k in ranked
        ]
        out.append(
            f"- {e['study']}: {100 * e['share_within_90pct']:.0f} % of the {e['points']} points "
            f"are within 90 % of the best score {e['best']['score']:.2f}; score lost over each "
            f"parameter's range, largest first: {'; '.join(parts)}."
        )
        if e["agent"].startswith("vgbp") and {"q", "model_k", "model_scaling"} <= set(oat):
            top = set(ranked[:3])
            claim = {"q", "model_k", "model_scaling"}
            verdict = (
                "reproduced"
                if top == claim
                else f"partly ({', '.join(SYMBOLS.get(k, k) for k in sorted(claim & top))} "
                "among the three largest)"
                if claim & top
                else "differs"
            )
            out.append(
                "  Thesis 8-1: 'the learning behavior of VGBP is influenced mostly by the "
                f"initial matrix A₀ and the LLR parameters W and K': {verdict}."
            )
    return out


def document(md: Path, done: dict[str, Sweep], missing: list[str], skipped: dict) -> str:
    efforts = json.loads(md.with_suffix(".json").read_text())["studies"]
    lines = [
        "# Learning-parameter sensitivity on the pendulum swing-up",
        "",
        "Generated by `python scripts/reproduce_sensitivity.py` (sweeps under",
        "`runs/sensitivity/AGENT/`). Each agent's parameters are varied one at a time around",
        "the task file's tuned values (the thesis' design); every point runs the same seeds.",
        "",
        "Repetitions (exactly, counted from the finished files): "
        + "; ".join(
            f"{e['study']}: {e['points']} points × "
            f"{'/'.join(str(r) for r in e['reps'])} repetitions × {e['trials']} trials"
            for e in efforts
        )
        + ". Parameters: "
        + "; ".join(
            f"{a}: " + ", ".join(SYMBOLS.get(k, k) for k in s.keys) for a, s in done.items()
        )
        + ".",
        "",
    ]
    lines += [
        f"Cost: the trials took {trial_seconds(md.parent, efforts) / 60:.1f} min in all "
        "(sum of the trials' wall times, `wall_s`, over every repetition; on the shared "
        "2-core machine, with other work running).",
        "",
    ]
    if missing:
        lines += [
            f"Not registered in this version, so not swept: {', '.join(missing)} "
            "(the script includes them once they are).",
            "",
        ]
    for agent, reason in skipped.items():
        lines += [f"Skipped {agent}: {reason}", ""]
    lines += ["## Findings", ""] + ranking(efforts) + findings(efforts) + [""]
    lines += ["![sensitivity](figures/sensitivity.png)", ""]
    body = md.read_text().split("\n", 1)[1]  # without its title
    return "\n".join(lines) + body


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reps", type=int, default=5)
    parser.add_argument("--trials", type=int, default=60)
    parser.add_argument("--seed", type=int, default=2024)
    parser.add_argument("--workers", type=int, default=None)
    parser.add_argument("--agents", help="comma-separated subset of: " + ", ".join(GRIDS))
    parser.add_argument("--out", type=Path, default=Path("runs/sensitivity"))
    parser.add_argument("--docs", type=Path, default=Path("docs/results"))
    args = parser.parse_args()
    wanted = args.agents.split(",") if args.agents else list(GRIDS)
    agent_class("vgbp-lstd")  # loads the registry
    missing = [a for a in wanted if a not in AGENTS]
    done: dict[str, Sweep] = {}
    skipped: dict[str, str] = {}
    for agent in (a for a in wanted if a in AGENTS):
        sweep = agent_sweep(agent, args.reps, args.trials, args.seed)
        print(f"== {agent}: one-at-a-time over {', '.join(sweep.keys)}", flush=True)
        try:
            run_sweep(sweep, args.out / agent, workers=args.workers)
        except UserError as exc:
            print(f"skipped {agent}: {exc}", flush=True)
            skipped[agent] = str(exc)
            continue
        done[agent] = sweep
    report = sensitivity_report([args.out / a for a in done], args.out)
    figures = args.docs / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    shutil.copy(args.out / "sensitivity.png", figures / "sensitivity.png")
    target = args.docs / "sensitivity.md"
    target.write_text(document(report, done, missing, skipped))
    print(f"wrote {target}")


if __name__ == "__main__":
    main()
