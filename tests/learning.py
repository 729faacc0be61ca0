"""The slow tests' learning checks, each on one whole repetition, and how often they pass.

A learning curve is one draw. Whether a repetition learns depends on its seed and, through
rounding, on the CPU's kernels: NumPy picks AVX2 or AVX-512 loops and OpenBLAS its kernels
by CPU, and repetition 0 of ``sac`` on the arm learned with NumPy's X86_V4 loops disabled
and not with them. So a slow test asks that **one of the first n repetitions** passes its
check, with n the smallest number (at least 2) for which a miss has less than 1 % chance
at the share of 20 repetitions that passed: the smaller of the two shares measured with
NumPy's X86_V4 loops and without them (docs/results/learning-checks.md):

    python tests/learning.py [--reps 20] [CHECK ...]      # the shares, for CHECKS below
    NPY_DISABLE_CPU_FEATURES=X86_V4 python tests/learning.py ...

A check is a function of the repetition index returning (passed, the figures it judged).
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from fractions import Fraction

import numpy as np
import pytest

from lrsel.agents import agent_class
from lrsel.analysis import learned_a_regulator
from lrsel.experiment import RunConfig, new_agent, run_repetition
from lrsel.rewards import wrap_angle
from lrsel.spec import load_spec

PEND, ARM = "pendulum-swingup", "arm-regulator"
PEND_ZERO_RETURN = -4934.8  # THESIS-AC 0.6 (M6): the zero action on the pendulum
ARM_ZERO_RETURN = -50000.0  # 200 steps of -(200 + 50) from a corner (±1, 0, ±1, 0)
AC_AGENTS = ("sac", "vac-lstd", "nac-lstd", "vac-td", "nac-td")

Check = Callable[[int], tuple[bool, tuple]]


def _returns(task: str, agent: str, trials: int, rep: int) -> np.ndarray:
    params = agent_class(agent).resolve_params(load_spec(task))
    rows = run_repetition(RunConfig(task, agent, params, trials=trials), rep)
    return np.array([r[1] for r in rows])


def pendulum_ac(agent: str, trials: int) -> Check:
    """The last 10 trials beat the zero action by 1500, and the actor was updated."""

    def check(rep: int) -> tuple[bool, tuple]:
        params = agent_class(agent).resolve_params(load_spec(PEND))
        config = RunConfig(PEND, agent, params, trials=trials)
        learner = new_agent(config, rep)
        rows = run_repetition(config, rep, agent=learner)
        last = np.mean([r[1] for r in rows[-10:]])
        return bool(last > PEND_ZERO_RETURN + 1500 and learner.actor_updates > 0), (round(last),)

    return check


def arm_ac(agent: str, trials: int) -> Check:
    """:func:`lrsel.analysis.learned_a_regulator` on the arm (the trap of a joint driven into
    its stop at once; the old arm defaults of vac-lstd and vac-td fell into it every time)."""

    def check(rep: int) -> tuple[bool, tuple]:
        params = agent_class(agent).resolve_params(load_spec(ARM))
        rows = run_repetition(RunConfig(ARM, agent, params, trials=trials), rep)
        returns = np.array([r[1] for r in rows])
        at_stop = np.array([r[4] for r in rows])
        figures = (round(returns[:5].mean()), round(returns[-10:].mean()), int(at_stop[-10:].sum()))
        return bool(learned_a_regulator(returns, at_stop, ARM_ZERO_RETURN)), figures

    return check


def swing_up(agent: str, trials: int, first: int, last: int) -> Check:
    """The mean of the ``last`` trials above half the zero action's return and 1500 above
    the mean of the ``first`` trials (zero action −4935; a learned swing-up ≈ −1400)."""

    def check(rep: int) -> tuple[bool, tuple]:
        R = _returns(PEND, agent, trials, rep)
        end, start = R[-last:].mean(), R[:first].mean()
        ok = end > 0.5 * PEND_ZERO_RETURN and end > start + 1500
        return bool(ok), (round(start), round(end))

    return check


def q_auto_swing_up(rep: int) -> tuple[bool, tuple]:
    """Section 7-1-1: A₀ = 10⁻³I overfits and never swings up (our q-study: final return
    −3529, success 0 %). q=auto starts there, must detect it (A₀ enlarged to 10⁻² I first)
    and learn the swing-up: the last 20 trials above −2000 on average, 80 % of them within
    0.3 rad of upright (the swing count's M5 test)."""
    params = agent_class("vgbp-lstd").resolve_params(load_spec(PEND), {"q": "auto"})
    assert params["q_auto_start"] == 1e-3
    seen = {}

    class Watch:
        def start(self, config, rep, env, agent):
            seen["agent"] = agent

        def end_trial(self, record, env, agent):
            theta = wrap_angle(record.states[:, 0])  # the true state is not wrapped
            seen.setdefault("top", []).append(float(np.abs(theta).min()))

        def close(self):
            pass

    config = RunConfig(PEND, "vgbp-lstd", params, trials=80)
    rows = run_repetition(config, rep, observer=Watch())
    history = seen["agent"].auto_q.history
    detected = bool(history) and history[0][1] == pytest.approx(1e-2)
    last = np.mean([r[1] for r in rows[-20:]])
    upright = float(np.mean(np.array(seen["top"][-20:]) < 0.3))
    return bool(detected and last > -2000.0 and upright >= 0.8), (detected, round(last), upright)


# name: (check, repetitions of 20 that passed, the smaller of the two kernel sets' counts)
CHECKS: dict[str, tuple[Check, int]] = {
    "pendulum-sac": (pendulum_ac("sac", 60), 12),  # 12 and 13 of 20 (60 trials; 100: 17)
    "pendulum-vac-lstd": (pendulum_ac("vac-lstd", 40), 16),  # 16 and 16
    "pendulum-nac-lstd": (pendulum_ac("nac-lstd", 40), 19),  # 19 and 19
    "pendulum-vac-td": (pendulum_ac("vac-td", 40), 5),  # 7 and 5 (80 trials: 9 and 9)
    "pendulum-nac-td": (pendulum_ac("nac-td", 40), 15),  # 16 and 15
    "arm-sac": (arm_ac("sac", 200), 18),  # 19 and 18 (60 trials: 4 of 10)
    "arm-vac-lstd": (arm_ac("vac-lstd", 30), 16),  # 16 and 20
    "arm-nac-lstd": (arm_ac("nac-lstd", 30), 20),  # 20 and 20
    "arm-vac-td": (arm_ac("vac-td", 50), 7),  # 7 and 7: the same 13 sit in the trap
    "arm-nac-td": (arm_ac("nac-td", 60), 19),  # 19 and 19 (30 trials: 13)
    "mlac-swing-up": (swing_up("mlac", 25, first=3, last=5), 14),  # 14 and 14
    "sarsa-swing-up": (swing_up("sarsa", 100, first=10, last=10), 20),  # 20 and 20
    "q-auto-swing-up": (q_auto_swing_up, 16),  # 16 and 17
}


def repetitions_for(passed: int, of: int = 20, miss: Fraction = Fraction(1, 100)) -> int:
    """The smallest n ≥ 2 with (1 − passed/of)ⁿ < ``miss``: the repetitions to try (in
    exact fractions: 1 − 18/20 in floats is below 0.1, and its square below 0.01)."""
    fail = Fraction(of - passed, of)
    n = 2
    while fail**n >= miss:
        n += 1
    return n


def assert_one_repetition_passes(name: str) -> None:
    """Run repetitions 0, 1, … of check ``name`` until one passes; fail after n of them."""
    check, passed = CHECKS[name]
    n = repetitions_for(passed)
    tried = []
    for rep in range(n):
        ok, figures = check(rep)
        if ok:
            return
        tried.append((rep, figures))
    pytest.fail(f"{name}: none of the first {n} repetitions passed (rep, figures): {tried}")


def _run(name: str, rep: int) -> bool:
    return CHECKS[name][0](rep)[0]


def _shares(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description="Share of repetitions that pass each check.")
    parser.add_argument("checks", nargs="*", metavar="CHECK", help="default: all")
    parser.add_argument("--reps", type=int, default=20, help="repetitions per check")
    args = parser.parse_args(argv)
    unknown = sorted(set(args.checks) - set(CHECKS))
    if unknown:
        parser.error(f"unknown check(s) {', '.join(unknown)}; accepted: {', '.join(CHECKS)}")
    if args.reps < 1:
        parser.error(f"--reps: expected at least 1, got {args.reps}")
    with ProcessPoolExecutor(os.cpu_count()) as pool:
        for name in args.checks or CHECKS:
            passed = pool.map(_run, [name] * args.reps, range(args.reps))
            failed = [rep for rep, ok in enumerate(passed) if not ok]
            print(f"{name}: {args.reps - len(failed)}/{args.reps} passed; failed: {failed}",
                  flush=True)  # fmt: skip
    return 0


if __name__ == "__main__":
    try:
        sys.exit(_shares(sys.argv[1:]))
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        sys.exit(130)
