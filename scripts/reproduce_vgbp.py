"""Reproduce the VGBP results of thesis chapters 6 and 7 and write docs/results/vgbp.md.

Runs (resumable: a study whose summary.json exists is not run again):
  pendulum: VGBP-LSTD, VGBP-LLR, VGBP-TD (200 trials, Figure 6-2);
            the A0 = qI study, q in 1e-3 .. 10 (Figure 7-2);
            the lambda study, lambda in {0, 0.3, 0.6, 0.85} (Figures 7-3, 7-4);
  arm:      VGBP-LSTD, first-order and next-state action forms (>= 100 blocks, Figure 6-6).

    python scripts/reproduce_vgbp.py [--reps 20] [--workers N] [--out runs/reproduce_vgbp]
"""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass, field
from pathlib import Path

from lrsel.agents import agent_class
from lrsel.experiment import RunConfig, run_experiment
from lrsel.plotting import plot_runs
from lrsel.spec import load_spec

PEND, ARM = "pendulum-swingup", "arm-regulator"


@dataclass(frozen=True)
class Study:
    name: str
    task: str
    agent: str
    trials: int
    overrides: dict[str, str] = field(default_factory=dict)


def studies(pend_trials: int, arm_trials: int) -> list[Study]:
    out = [
        Study("pendulum_vgbp-lstd", PEND, "vgbp-lstd", pend_trials),
        Study("pendulum_vgbp-llr", PEND, "vgbp-llr", pend_trials),
        Study("pendulum_vgbp-td", PEND, "vgbp-td", pend_trials),
    ]
    out += [
        Study(f"pendulum_q{q}", PEND, "vgbp-lstd", pend_trials, {"q": q})
        for q in ("0.001", "0.01", "0.1", "1", "10")
    ]
    out += [
        Study(f"pendulum_lam{lam}", PEND, "vgbp-lstd", pend_trials, {"lam": lam})
        for lam in ("0", "0.6", "0.85")
    ]
    out += [
        Study("arm_vgbp-lstd", ARM, "vgbp-lstd", arm_trials),
        Study(
            "arm_vgbp-lstd_next-state", ARM, "vgbp-lstd", arm_trials, {"action_form": "next_state"}
        ),
    ]
    return out


def run_study(study: Study, root: Path, reps: int, workers: int | None, seed: int) -> dict:
    out = root / study.name
    summary = out / "summary.json"
    if summary.is_file():
        data = json.loads(summary.read_text())
        if data["reps"] == reps and data["trials"] == study.trials:
            return data
    out.mkdir(parents=True, exist_ok=True)
    for old in out.glob("rep-*"):
        old.unlink()
    spec = load_spec(study.task)
    params = agent_class(study.agent).resolve_params(spec, study.overrides)
    config = RunConfig(study.task, study.agent, params, "nominal", study.trials, reps, seed)
    print(f"== {study.name}: {reps} x {study.trials} trials", flush=True)
    return run_experiment(config, out, workers=workers, progress=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reps", type=int, default=20)
    parser.add_argument("--pendulum-trials", type=int, default=200)
    parser.add_argument("--arm-blocks", type=int, default=100, help="blocks of four arm trials")
    parser.add_argument("--workers", type=int, default=None)
    parser.add_argument("--seed", type=int, default=2024)
    parser.add_argument("--out", type=Path, default=Path("runs/reproduce_vgbp"))
    parser.add_argument("--only", nargs="*", help="run only these studies (names)")
    args = parser.parse_args()
    results = {}
    for study in studies(args.pendulum_trials, 4 * args.arm_blocks):
        if args.only and study.name not in args.only:
            continue
        results[study.name] = run_study(study, args.out, args.reps, args.workers, args.seed)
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
        dirs = [args.out / n for n in names if (args.out / n / "summary.json").is_file()]
        if len(dirs) == len(names):
            plot_runs(dirs, figures / fig, labels)
            print(f"wrote {figures / fig}")
    (args.out / "results.json").write_text(json.dumps(results, indent=2))
    print(f"wrote {args.out / 'results.json'}")


if __name__ == "__main__":
    main()
