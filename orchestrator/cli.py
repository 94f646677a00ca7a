"""Command line: a thin layer over the Python API."""
from __future__ import annotations

import argparse
import sys

from . import fmus


def _cmd_fmus(args: argparse.Namespace) -> int:
    if args.copy:
        for p in fmus.copy_fmus(args.copy, args.model or None):
            print(p)
    else:
        for m in args.model or fmus.MODEL_IDENTIFIERS:
            print(f"{m}\t{fmus.fmu_path(m)}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m orchestrator", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)
    f = sub.add_parser("fmus", help="print the paths of the built-in FMUs, or copy them")
    f.add_argument("--copy", metavar="DIR", help="copy the .fmu files into DIR")
    f.add_argument("model", nargs="*", help="model identifiers (default: all)")
    f.set_defaults(func=_cmd_fmus)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (KeyError, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
