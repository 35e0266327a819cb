"""Run hydroarm's benchmarks: ``python benchmarks/run.py [--only GROUP]``.

Each group is a module ``benchmarks/bench_<group>.py`` with a function ``run() -> dict`` that
returns ``{"<group>.<name>.<metric>": value}`` (the metric names its unit: ``_us``, ``_s``,
``_pct``). This script prints one line ``key: value`` per figure, so ``make bench`` output can be
compared run to run and copied into the README.
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def _groups() -> dict[str, Path]:
    return {p.stem.removeprefix("bench_"): p for p in sorted(HERE.glob("bench_*.py"))}


def _load(name: str, path: Path):
    spec = importlib.util.spec_from_file_location(f"bench_{name}", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def main(argv: list[str] | None = None) -> int:
    groups = _groups()
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", help=f"run one group: {', '.join(groups)}")
    args = ap.parse_args(argv)
    if args.only and args.only not in groups:
        print(f"bench: unknown group {args.only!r}; valid groups: {', '.join(groups)}", file=sys.stderr)
        return 2
    for name, path in groups.items():
        if args.only and name != args.only:
            continue
        for key, value in _load(name, path).run().items():
            print(f"{key}: {value:.6g}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
