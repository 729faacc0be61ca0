"""Why an actor-critic does or does not learn on a task: per trial and per actor update.

Usage::

    python scripts/arm_ac_diagnostics.py AGENT TRIALS [KEY=VALUE ...] [seed=S] [task=T]

Runs repetition 0 of ``lrsel run T --agent AGENT --trials TRIALS --seed S`` (task default
arm-regulator) with the parameters set as ``--set`` would, and prints one line per trial:
return, steps, whether it ended at a joint stop, actor updates, max |ϑ| (N m on the arm)
and the critic's value at the first start state. For VAC/NAC it adds, over the updates of
the trial (medians): ‖w‖, max |F w|, the largest torque-weight change of one actor step,
and the *effectiveness* of the step directions w and F w,

    eff(g) = sqrt(Σ_j g_jᵀ (S/N) g_j) / ‖g‖,

the RMS change of the policy mean over the visited states (S/N, the Fisher estimate's
state second moment, without 1/σ²) per unit length of ϑ-step along g. A normalised NAC
step moves μ on the visited states by α_a·eff(w) RMS; the rest of its length goes into
directions the trajectories hardly excite (docs/results/actor-critic-arm.md).
"""

from __future__ import annotations

import sys

import numpy as np

from lrsel import experiment
from lrsel.agents import agent_class
from lrsel.experiment import RunConfig, repetition, zero_action_returns
from lrsel.spec import load_spec


def effectiveness(fisher, g: np.ndarray) -> float:
    """eff(g) of the module docstring (NaN before any sample or for g = 0)."""
    norm = float(np.linalg.norm(g))
    if fisher.N <= 0 or norm == 0.0:
        return float("nan")
    G = np.asarray(g).reshape(fisher.inv_var.size, fisher.n)
    return float(np.sqrt(np.einsum("ji,ik,jk->", G, fisher.S / fisher.N, G))) / norm


def main(argv: list[str]) -> None:
    name, trials = argv[0], int(argv[1])
    sets = dict(kv.split("=", 1) for kv in argv[2:])
    seed, task = int(sets.pop("seed", 0)), sets.pop("task", "arm-regulator")
    spec = load_spec(task)
    config = RunConfig(task, name, agent_class(name).resolve_params(spec, sets), trials=trials,
                       seed=seed)  # fmt: skip
    agent = experiment.new_agent(config, 0)
    log: list[tuple] = []
    if hasattr(agent, "angle"):
        passed = agent.angle.passed

        def logged(w, passed=passed):
            ok = passed(w)
            if ok and agent.p["actor_updates"]:
                Fw = agent.fisher.vanilla(w)
                step = agent.p["alpha_a"] * (Fw if agent.step_kind == "vanilla" else w)
                if agent.step_kind == "normalised":
                    step = step / max(float(np.linalg.norm(w)), 1e-300)
                log.append((agent.trial, float(np.linalg.norm(w)), float(np.abs(Fw).max()),
                            float(np.abs(step).max()), effectiveness(agent.fisher, w),
                            effectiveness(agent.fisher, Fw)))  # fmt: skip
            return ok

        agent.angle.passed = logged
    s0 = np.asarray(spec.initial_states[0], dtype=float)
    out: list[str] = []

    def on_trial() -> None:
        out.append(f"{np.abs(agent.policy.params).max():.3f} {agent.critic.value(s0):.0f}")

    rows = repetition(config, 0, on_trial=on_trial, agent=agent).rows
    print(f"{task} {name} {sets} seed {seed}: zero-action return "
          f"{np.mean(zero_action_returns(task, 'nominal')):.0f}")  # fmt: skip
    print(
        "trial return steps stop updates max|theta| V(s0) | median over updates: |w| "
        "max|Fw| max|step| eff(w) eff(Fw)"
    )
    L = np.array(log).reshape(-1, 6)
    for row, extra in zip(rows, out, strict=True):
        line = f"{row[0]:3d} {row[1]:9.0f} {row[3]:4d} {row[4]} {row[9]:4d} {extra}"
        sel = L[L[:, 0] == row[0] - 1]
        if len(sel):
            med = np.median(sel[:, 1:], axis=0)
            line += " | " + " ".join(f"{x:.3g}" for x in med)
        print(line)
    if len(L):
        med = np.nanmedian(L[:, 1:], axis=0)
        print("all updates | " + " ".join(f"{x:.3g}" for x in med))


if __name__ == "__main__":
    main(sys.argv[1:])
