"""CPU time of VGBP's next-state action search per call, on the calls of a real run.

    python scripts/bench_next_state.py [--cases pendulum-swingup:vgbp-lstd,...]
                                       [--trials 20] [--calls 400] [--rounds 5]

For each case ``TASK:AGENT`` (a VGBP agent with ``action_form=next_state``), one
repetition (seed 0) of ``--trials`` trials records the inputs of its last ``--calls``
searches (state, local model, start); then ``next_state_action`` runs on these inputs
with the critic as it ended the run, ``--rounds`` times, and the best CPU time per search
is printed with the critic evaluations per search: objective batches (V) and gradient
batches (∂V/∂s). The search sits in the middle of the agent's step, where
``block_split.py`` times it with the rest; here the host's drift between two runs is
shared by fewer calls. The same cases run on any tree, so ``PYTHONPATH=<tree>`` gives a
before/after comparison, as in docs/results/speed.md.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import contextlib  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import lrsel.agents.vgbp as vgbp  # noqa: E402
from lrsel.agents.registry import agent_class  # noqa: E402
from lrsel.errors import UserError  # noqa: E402
from lrsel.experiment import RunConfig, run_repetition  # noqa: E402
from lrsel.spec import load_spec  # noqa: E402

DEFAULT_CASES = (
    "pendulum-swingup:vgbp-lstd,pendulum-swingup:vgbp-td,pendulum-swingup:vgbp-llr,"
    "arm-regulator:vgbp-lstd,arm-regulator:vgbp-td"
)
OVERRIDES = {"action_form": "next_state"}


def parse_cases(text: str) -> list[tuple[str, str, dict]]:
    """``TASK:AGENT,...`` → (task, agent, resolved parameters); a UserError names a bad one."""
    cases = []
    for case in filter(None, text.split(",")):
        task, sep, agent = case.partition(":")
        if not sep:
            raise UserError(f"case {case!r} is not TASK:AGENT (e.g. pendulum-swingup:vgbp-td)")
        cases.append((task, agent, agent_class(agent).resolve_params(load_spec(task), OVERRIDES)))
    if not cases:
        raise UserError("--cases: no case given")
    return cases


def capture(task: str, agent: str, params: dict, trials: int, calls: int):
    """The inputs of the run's last ``calls`` searches and (critic, reward, γ, low, high)."""
    recorded, context = [], {}
    search = vgbp.next_state_action

    def recording(s, beta_s, beta_a, beta_b, critic, reward, gamma, low, high, start=None):
        recorded.append((s.copy(), beta_s.copy(), beta_a.copy(), beta_b.copy(), start.copy()))
        del recorded[:-calls]
        context["args"] = (critic, reward, gamma, low, high)
        return search(s, beta_s, beta_a, beta_b, critic, reward, gamma, low, high, start=start)

    vgbp.next_state_action = recording
    try:
        run_repetition(RunConfig(task, agent, params, trials=trials, seed=0), 0)
    finally:
        vgbp.next_state_action = search
    return recorded, context["args"]


@contextlib.contextmanager
def counted_queries(critic):
    """Count the critic's batch queries inside the block (the unchecked ones where it has
    them, which the search then uses; the checked ones on trees from before they existed);
    yields the counts, and puts the critic's own methods back on leaving."""
    names = ("batch_values", "batch_gradients")
    if not all(hasattr(critic, n) for n in names):
        names = ("value", "gradient")
    counts = dict.fromkeys(names, 0)
    for name in names:
        method = getattr(critic, name)

        def counted(X, _method=method, _name=name):
            counts[_name] += 1
            return _method(X)

        setattr(critic, name, counted)
    try:
        yield counts
    finally:
        for name in names:
            delattr(critic, name)


def measure(recorded, args, rounds: int) -> tuple[float, float, float]:
    """(best CPU µs per search, V batches per search, ∂V/∂s batches per search)."""
    search = vgbp.next_state_action

    def run_all() -> None:
        for s, beta_s, beta_a, beta_b, start in recorded:
            search(s, beta_s, beta_a, beta_b, *args, start=start)

    best = float("inf")
    for _ in range(rounds):
        t0 = time.process_time()
        run_all()
        best = min(best, (time.process_time() - t0) / len(recorded))
    with counted_queries(args[0]) as counts:
        run_all()
    values, gradients = counts.values()
    return best * 1e6, values / len(recorded), gradients / len(recorded)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", default=DEFAULT_CASES, help="comma-separated TASK:AGENT")
    parser.add_argument("--trials", type=int, default=20, help="trials of the recorded run")
    parser.add_argument("--calls", type=int, default=400, help="searches timed (the last)")
    parser.add_argument("--rounds", type=int, default=5, help="rounds over them, best kept")
    args = parser.parse_args()
    for name in ("trials", "calls", "rounds"):
        if getattr(args, name) < 1:
            parser.exit(2, f"bench_next_state: --{name} must be >= 1, got {getattr(args, name)}\n")
    try:
        cases = parse_cases(args.cases)
    except UserError as exc:  # unknown task or agent, or an agent without the search
        parser.exit(2, f"bench_next_state: {exc}\n")
    print(f"{'task':17s} {'agent':10s} {'searches':>8s} {'µs/search':>10s} {'V':>5s} {'∂V/∂s':>6s}")
    for task, agent, params in cases:
        recorded, context = capture(task, agent, params, args.trials, args.calls)
        us, values, gradients = measure(recorded, context, args.rounds)
        print(
            f"{task:17s} {agent:10s} {len(recorded):8d} {us:10.1f} {values:5.2f} {gradients:6.2f}"
        )
        sys.stdout.flush()


if __name__ == "__main__":
    try:
        main()
    except KeyboardInterrupt:
        print(
            "bench_next_state: interrupted, nothing printed for the unfinished case",
            file=sys.stderr,
        )
        raise SystemExit(130) from None
