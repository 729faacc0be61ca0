"""Learning curves of every registered agent for a fixed seed, recorded and compared bit for bit.

The identity check of issue 18: a change made for speed must leave every curve identical, or
each difference explained. One tree records, another records, ``compare`` says which cases
differ, from which trial and by how much.

    python scripts/curves.py record DIR [--cases vgbp-lstd,sac:critic=lstd,vgbp-lstd@setup]
    python scripts/curves.py compare DIR_BEFORE DIR_AFTER

A case is ``AGENT[:KEY=VALUE[;KEY=VALUE...]][@VARIANT]``; the default is every registered
agent plus ``vgbp-lstd:action_form=next_state``, ``sac:critic=lstd`` and ``vgbp-lstd@setup``,
each on both tasks (pendulum 30 trials, arm 6; ``--trials-pendulum``, ``--trials-arm``).
Per case ``record`` runs repetition 0 of seed 3 twice: plainly (what ``lrsel run`` does), and
with greedy evaluations (one trial after every third of the run) and an observer that keeps
every step's greedy action; then the agent is saved, loaded and run greedily for one trial.
It writes ``TASK--CASE.npz`` with the numeric columns of the learning rows of both runs (wall
time left out), the evaluation rows, the greedy actions, the reloaded trial's row, the
actor's parameters and V on a 9×9 grid of the first two state components (where the agent
has them). Written to a temporary file, then renamed. About 10 minutes for the default
cases on one core of a slow host.

Compare recordings made on one machine. NumPy and OpenBLAS choose their kernels by the CPU
(AVX2 or AVX-512 loops, OpenBLAS core types) and round differently in each: with NumPy's
AVX-512 loops switched off (``NPY_DISABLE_CPU_FEATURES=X86_V4``) 9 of 10 RBF and LLR
agent cases tried gave other curves, most from the first trial on. ``record`` writes the
recording machine's kernels to ``machine.json``; ``compare`` says first when they differ.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from lrsel.agents.registry import AGENTS, agent_class  # noqa: E402
from lrsel.errors import UserError  # noqa: E402
from lrsel.experiment import (  # noqa: E402
    ROW_COLUMNS,
    RunConfig,
    RunObserver,
    has_greedy_action,
    new_agent,
    repetition,
)
from lrsel.records import machine_description, write_json  # noqa: E402
from lrsel.spec import load_spec  # noqa: E402
from lrsel.variants import resolve_variant  # noqa: E402

TASKS = ("pendulum-swingup", "arm-regulator")
EXTRA_CASES = ("vgbp-lstd:action_form=next_state", "sac:critic=lstd", "vgbp-lstd@setup")
SEED = 3
_WALL = ROW_COLUMNS.index("wall_s")
_NUMBER = (int, float, np.number, np.bool_)
MACHINE = "machine.json"  # lrsel.records.machine_description() of the recording process


class GreedyActions(RunObserver):
    """Every step's greedy action, as the runner records it."""

    def __init__(self) -> None:
        self.actions: list[np.ndarray] = []

    def end_trial(self, record, env, agent) -> None:
        self.actions.append(np.asarray(record.greedy_actions, dtype=float).ravel())


def parse_case(case: str) -> tuple[str, dict[str, str], str]:
    """``AGENT[:K=V;K=V][@VARIANT]`` → (agent, overrides, variant)."""
    case, _, variant = case.partition("@")
    agent, _, sets = case.partition(":")
    pairs = [kv for kv in sets.split(";") if kv]
    if any("=" not in kv for kv in pairs):
        raise ValueError(f"parameters must be KEY=VALUE separated by ';', got {sets!r}")
    overrides = dict(kv.split("=", 1) for kv in pairs)
    return agent, overrides, variant or "nominal"


def numeric(rows: list[tuple], skip: int | None = None) -> np.ndarray:
    """``rows`` as floats, column ``skip`` left out: numbers as they are, anything else (None,
    text) as NaN; the text is compared through :func:`texts`."""
    out = [
        [float(v) if isinstance(v, _NUMBER) else np.nan for j, v in enumerate(r) if j != skip]
        for r in rows
    ]
    return np.array(out, dtype=float)


def texts(rows: list[tuple]) -> np.ndarray:
    """The non-numeric entries of ``rows`` (e.g. a divergence reason), as text."""
    return np.array([["" if isinstance(v, _NUMBER) else repr(v) for v in r] for r in rows])


def run_case(task: str, case: str, trials: int) -> dict[str, np.ndarray]:
    agent, overrides, variant = parse_case(case)
    cls = agent_class(agent)
    params = cls.resolve_params(load_spec(task), overrides)
    plain = RunConfig(task, agent, params, variant, trials, 1, SEED)
    rows = repetition(plain, 0).rows
    out = {"rows": numeric(rows, _WALL), "row_texts": texts(rows)}
    greedy = has_greedy_action(cls)
    evaluated = RunConfig(
        task, agent, params, variant, trials, 1, SEED, max(trials // 3, 1) if greedy else 0, 1
    )
    observer = GreedyActions()
    learner = new_agent(evaluated, 0)
    result = repetition(evaluated, 0, observer=observer, agent=learner)
    out["observed_rows"] = numeric(result.rows, _WALL)
    if result.evaluations:
        out["evaluations"] = numeric(result.evaluations)
    theta = learner.actor_parameters()
    if theta is not None:
        out["actor_parameters"] = np.array(theta, dtype=float)
    domain = learner.state_domain()
    if domain is not None:
        low, high = domain
        axes = [np.linspace(lo, hi, 9) for lo, hi in zip(low[:2], high[:2], strict=True)]
        axes += [0.5 * (lo + hi) for lo, hi in zip(low[2:], high[2:], strict=True)]
        value = learner.value_map(axes)
        if value is not None:
            out["value_map"] = np.asarray(value, dtype=float)
    if greedy:
        with tempfile.TemporaryDirectory(prefix="lrsel-curves-") as tmp:
            learner.save(Path(tmp) / "agent")
            trained = cls.load(Path(tmp) / "agent")
        trained.greedy = True
        again = RunConfig(task, agent, params, variant, 1, 1, SEED)
        out["reloaded_rows"] = numeric(
            repetition(again, 0, observer=observer, agent=trained).rows, _WALL
        )
    if observer.actions:
        out["greedy_actions"] = np.concatenate(observer.actions)
    return out


def record(out_dir: Path, cases: list[str], trials: dict[str, int]) -> None:
    out_dir.mkdir(parents=True, exist_ok=True)
    write_json(out_dir / MACHINE, machine_description())
    for task in TASKS:
        for case in cases:
            path = out_dir / f"{task}--{case}.npz"
            arrays = run_case(task, case, trials[task])
            tmp = path.with_name(path.name + ".tmp")  # not *.npz: compare never reads it
            with tmp.open("wb") as f:
                np.savez(f, **arrays)
            tmp.replace(path)
            last = arrays["rows"][-1, ROW_COLUMNS.index("return")]
            print(f"{path.name}: {len(arrays['rows'])} trials, last return {last:.6g}")


def _max_rel(a: np.ndarray, b: np.ndarray) -> float:
    scale = np.maximum(np.abs(a), np.abs(b))
    with np.errstate(invalid="ignore", divide="ignore"):
        rel = np.where(scale > 0, np.abs(a - b) / scale, 0.0)
    return float(np.nanmax(rel)) if rel.size else 0.0


def _same(x: np.ndarray, y: np.ndarray) -> bool:
    """Equal shapes and entries, bit for bit (NaN equal to NaN in float arrays)."""
    return x.shape == y.shape and np.array_equal(x, y, equal_nan=x.dtype.kind == "f")


def _machine(folder: Path) -> dict[str, str]:
    """The folder's machine description, ``{}`` if it was recorded without one."""
    path = folder / MACHINE
    return json.loads(path.read_text()) if path.is_file() else {}


def compare(before: Path, after: Path) -> int:
    """Print one line per recorded case; 1 if any case differs or is missing, else 0.

    First, if the two folders were recorded with other CPU kernels (``machine.json``), a
    line saying so: then a difference need not come from the code.
    """
    machines = [_machine(before), _machine(after)]
    missing = [str(d) for d, m in zip((before, after), machines, strict=True) if not m]
    if missing:
        print(f"no {MACHINE} in {' and '.join(missing)} (recorded by an older curves.py): "
              "whether both used the same CPU kernels is not known")  # fmt: skip
    elif machines[0] != machines[1]:
        what = [
            f"{k} {machines[0].get(k)!r} vs {machines[1].get(k)!r}"
            for k in sorted(set(machines[0]) | set(machines[1]))
            if machines[0].get(k) != machines[1].get(k)
        ]  # fmt: skip
        print(f"recorded with other CPU kernels ({'; '.join(what)}): their rounding differs, "
              "so differences below need not come from the code")  # fmt: skip
    bad = 0
    for path in sorted(before.glob("*.npz")):
        other = after / path.name
        name = path.name.removesuffix(".npz")
        if not other.exists():
            print(f"{name:<52} missing in {after}")
            bad += 1
            continue
        a, b = np.load(path), np.load(other)
        differ = [
            k for k in sorted(set(a.files) | set(b.files))
            if k not in a.files or k not in b.files or not _same(a[k], b[k])
        ]  # fmt: skip
        if not differ:
            print(f"{name:<52} identical ({len(a['rows'])} trials, {len(a.files)} arrays)")
            continue
        bad += 1
        what = []
        for k in differ:
            if (
                k in a.files
                and k in b.files
                and a[k].shape == b[k].shape
                and a[k].dtype.kind == "f"
            ):
                first = ""
                if a[k].ndim == 2:
                    rows = np.flatnonzero(
                        ~np.all((a[k] == b[k]) | (np.isnan(a[k]) & np.isnan(b[k])), axis=1)
                    )
                    first = f" from row {rows[0] + 1}"
                what.append(f"{k}{first} (max rel {_max_rel(a[k], b[k]):.2g})")
            else:
                what.append(f"{k} (text, shape or presence)")
        print(f"{name:<52} DIFFERS: {', '.join(what)}")
    return 1 if bad else 0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="cmd", required=True)
    rec = sub.add_parser("record", help="record every case into DIR")
    rec.add_argument("out", type=Path)
    rec.add_argument("--cases", help="comma-separated cases (default: every agent + extras)")
    rec.add_argument("--trials-pendulum", type=int, default=30)
    rec.add_argument("--trials-arm", type=int, default=6)
    cmp_ = sub.add_parser("compare", help="compare two recorded folders")
    cmp_.add_argument("before", type=Path)
    cmp_.add_argument("after", type=Path)
    args = parser.parse_args()
    if args.cmd == "compare":
        if not any(args.before.glob("*.npz")):
            parser.exit(2, f"curves.py: no recorded cases (*.npz) in {args.before}\n")
        sys.exit(compare(args.before, args.after))
    agent_class("zero")  # registers every agent
    cases = args.cases.split(",") if args.cases else [*AGENTS, *EXTRA_CASES]
    for case in cases:  # every case resolvable on both tasks before anything runs
        try:
            agent, overrides, variant = parse_case(case)
            for task in TASKS:
                spec = load_spec(task)
                agent_class(agent).resolve_params(spec, overrides)
                resolve_variant(spec, variant)
        except (UserError, ValueError) as exc:
            parser.exit(2, f"curves.py: case {case!r}: {exc}\n")
    try:
        record(args.out, cases, {TASKS[0]: args.trials_pendulum, TASKS[1]: args.trials_arm})
    except KeyboardInterrupt:
        parser.exit(130, f"curves.py: interrupted; the cases written in {args.out} are whole\n")


if __name__ == "__main__":
    main()
