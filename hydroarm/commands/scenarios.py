"""``hydroarm scenarios``: list the built-in scenarios with a one-line description each."""

from __future__ import annotations


def add_parser(sub) -> None:
    p = sub.add_parser("scenarios", help="list the built-in scenarios", description=__doc__)
    p.set_defaults(func=run)


def run(args) -> int:
    from hydroarm.sim.scenario import builtin_scenarios

    items = builtin_scenarios()
    width = max(map(len, items)) + 2
    for name, desc in items.items():
        print(f"{name:<{width}}{desc}")
    return 0
