"""Named blocks of the kernels' flat arrays: offsets derived from one declaration.

The compiled kernels take few, packed float64 arrays (numba's per-argument dispatch costs more
than the arithmetic at this size), so every array has a layout: which entries (or rows) hold
what. Each layout is declared once, as an ordered list of named blocks with their widths;
:func:`layout` lays them end to end and gives every block's offset and the total size::

    PARAMS = layout(("KIND", 1), ("A1", 1), ("D", 3))
    PARAMS["A1"] == 1, PARAMS.size == 5, PARAMS.slice("D") == slice(2, 5)

The kernel modules copy the offsets into module-level ints (``I_A1 = PARAMS["A1"]``), which
numba freezes into the compiled code as constants, exactly as a literal. :func:`check_constants`
(run by tests/test_layouts.py over every layout) finds a module-level constant that is not its
layout's offset, and two blocks or two constants that overlap, so that a block added by hand
with a guessed offset fails a test instead of silently sharing entries with another one.

The offsets end up inside compiled code, so this file is part of the numba cache key
(:data:`hydroarm._jit_cache.CONSTANT_FILES`).
"""

from __future__ import annotations

from collections.abc import Mapping
from itertools import pairwise
from types import ModuleType

__all__ = ["Layout", "check_constants", "layout"]


class Layout(Mapping):
    """Blocks laid end to end from ``base``: ``layout[name]`` is a block's first index."""

    def __init__(self, blocks: tuple[tuple[str, int], ...], base: int = 0) -> None:
        offsets: dict[str, int] = {}
        widths: dict[str, int] = {}
        at = int(base)
        for entry in blocks:
            name, width = entry
            if not isinstance(name, str) or not name.isidentifier():
                raise ValueError(f"layout: block name must be an identifier, got {name!r}")
            if name in offsets:
                raise ValueError(f"layout: block {name!r} declared twice")
            if not isinstance(width, int) or isinstance(width, bool) or width < 1:
                raise ValueError(f"layout: block {name!r} needs a whole width >= 1, got {width!r}")
            offsets[name] = at
            widths[name] = width
            at += width
        self.base = int(base)
        self.offsets = offsets
        self.widths = widths
        self.end = at  #: one past the last block (base + size)
        self.size = at - self.base  #: the entries the blocks take together

    def __getitem__(self, name: str) -> int:
        return self.offsets[name]

    def __iter__(self):
        return iter(self.offsets)

    def __len__(self) -> int:
        return len(self.offsets)

    def slice(self, name: str) -> slice:
        """The entries of block ``name``."""
        start = self.offsets[name]
        return slice(start, start + self.widths[name])

    def overlaps(self) -> list[tuple[str, str]]:
        """Pairs of blocks that share an entry (none for a layout built by :func:`layout`)."""
        spans = sorted((self.offsets[n], self.offsets[n] + self.widths[n], n) for n in self.offsets)
        return [(a, b) for (_, end_a, a), (start_b, _, b) in pairwise(spans) if start_b < end_a]

    def __repr__(self) -> str:
        body = ", ".join(f"{n}={self.offsets[n]}" + (f"+{w}" if (w := self.widths[n]) > 1 else "")
                         for n in self.offsets)
        return f"Layout({body}; size={self.size})"


def layout(*blocks: tuple[str, int], base: int = 0) -> Layout:
    """The offsets of ``blocks`` (``(name, width)`` pairs, in order) laid end to end from ``base``."""
    return Layout(tuple(blocks), base)


def check_constants(module: ModuleType, lay: Layout, prefix: str, size: str | None = None) -> list[str]:
    """What is wrong with ``module``'s constants ``prefix + NAME`` for layout ``lay`` (empty: nothing).

    Every block must have its constant, equal to the block's offset; every int constant with the
    prefix must be a block's (an extra one is an offset kept by hand); no two blocks may share an
    entry; ``size`` names the module's constant that must equal the layout's size.
    """
    problems = []
    values = {n[len(prefix):]: v for n, v in vars(module).items()
              if n.startswith(prefix) and isinstance(v, int) and not isinstance(v, bool)}
    for name, offset in lay.offsets.items():
        if name not in values:
            problems.append(f"{module.__name__}: no constant {prefix}{name} for block {name!r}")
        elif values[name] != offset:
            problems.append(f"{module.__name__}.{prefix}{name} = {values[name]}, but block {name!r} is at {offset}")
    for name in sorted(set(values) - set(lay.offsets)):
        problems.append(f"{module.__name__}.{prefix}{name} = {values[name]} is not a block of its layout {lay!r}")
    # the entries each constant claims (its block's width; 1 for a constant outside the layout)
    spans = sorted((v, v + lay.widths.get(n, 1), n) for n, v in values.items())
    for (start_a, end_a, a), (start_b, _, b) in pairwise(spans):
        if start_b < end_a:
            problems.append(f"{module.__name__}: {prefix}{a} [{start_a}, {end_a}) and {prefix}{b} (at {start_b}) "
                            f"overlap")
    for a, b in lay.overlaps():
        problems.append(f"{module.__name__}: blocks {a!r} and {b!r} overlap in {lay!r}")
    if size is not None and getattr(module, size, None) != lay.end:
        problems.append(f"{module.__name__}.{size} = {getattr(module, size, None)!r}, layout ends at {lay.end}")
    return problems
