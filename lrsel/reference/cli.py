"""``lrsel reference TASK [--variant V] [--out DIR] [--force]``: compute or show the cached
optimal-control reference and baselines of a task."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from lrsel.errors import UserError


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register the ``reference`` subcommand on an argparse ``subparsers`` object."""
    p = subparsers.add_parser(
        "reference",
        help="optimal-control reference returns of a task (shipped for the nominal tasks; "
        "computed once per variant, then cached)",
    )
    p.add_argument("task", help="task name (see 'lrsel list')")
    p.add_argument("--variant", default="nominal", help="model/environment variant")
    p.add_argument(
        "--out",
        help="cache folder for the reference JSON (default: the per-user cache, "
        "$XDG_CACHE_HOME/lrsel/references or ~/.cache/lrsel/references)",
    )
    p.add_argument("--force", action="store_true", help="recompute even if a cache is valid")
    p.set_defaults(func=cmd_reference)
    return p


def cmd_reference(args: argparse.Namespace) -> int:
    """Print the reference and baseline returns; compute and cache them when needed."""
    from lrsel.reference.compute import reference_returns
    from lrsel.spec import load_spec
    from lrsel.variants import resolve_variant

    spec = load_spec(args.task)
    resolve_variant(spec, args.variant)
    out = Path(args.out) if args.out else None
    if out is not None and out.exists() and not out.is_dir():
        raise UserError(f"--out {out} exists and is not a folder")
    ref = reference_returns(args.task, args.variant, cache_dir=out, force=args.force)
    width = max(len(k) for k in ref["per_start"])
    for key, values in ref["per_start"].items():
        per = ", ".join(f"{v:.2f}" for v in values)
        print(f"{key:<{width}}  {ref[key]:12.2f}   per start: {per}")
    print(ref["cached_in"], file=sys.stderr)
    return 0
