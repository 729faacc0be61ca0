"""Compute the optimal-control references of every task and print their Markdown table.

The nominal variant unless one is given; the table is that of docs/results/references.md.

    python scripts/compute_references.py [--variant V] [--out DIR] [--force] [--ship] [TASK ...]

``--ship`` also writes each record into the package (``lrsel/reference/data``), as the
shipped reference: do so when the model, the task or the method changes (a test fails
while a shipped reference is stale).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from lrsel.reference import reference_returns
from lrsel.reference.compute import current_record
from lrsel.reference.store import ship
from lrsel.spec import task_names


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("tasks", nargs="*")
    p.add_argument("--variant", default="nominal")
    p.add_argument("--out", type=Path, default=None)
    p.add_argument("--force", action="store_true")
    p.add_argument("--ship", action="store_true", help="write into lrsel/reference/data")
    args = p.parse_args()
    print("| task | optimum R | optimum R_γ | zero R | zero R_γ | random R | random R_γ | s |")
    print("|---|---|---|---|---|---|---|---|")
    for task in args.tasks or task_names():
        ref = reference_returns(task, args.variant, args.out, force=args.force)
        keys = (
            "optimum_return",
            "optimum_discounted_return",
            "zero_return",
            "zero_discounted_return",
            "random_return",
            "random_discounted_return",
        )
        record, _ = current_record(task, args.variant, args.out)
        if args.ship:
            ship(record)
        seconds = record["seconds"]
        print(f"| {task} | " + " | ".join(f"{ref[k]:.1f}" for k in keys) + f" | {seconds} |")


if __name__ == "__main__":
    main()
