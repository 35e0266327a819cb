"""Each actuator law is written in exactly one package file, the home docs/architecture.md names.

The package's code (strings and comments left out, tokens joined by single spaces) is searched
for each law's tell-tale expression. The patterns are written to match the forms the law takes
when written out by hand — the hinge's ``2 d1 d2 cos``, ``A1 · P1 − A2 · P2`` with any indexing
(``prm[b + I_A1] * p[2 * i] - prm[b + I_A2] * p[2 * i + 1]``, ``self.area_1 * p1 - ...``),
``V0 + max(swept, 0)``, ``β / V``, the metering edges ``Ps − P1`` / ``Ps − P2``, ``sqrt(max(ΔP,
floor))``, ``β · A / V``, ``(κ1 · A1 + κ2 · A2) ·`` and ``κ1 · ξ1 + κ2 · ξ2`` — so a second
copy of a law (a kernel that inlines its own hinge, a class that recomputes the force in numpy)
is found, wherever in the package it is added.

Catches: a copy of Eq. 3–4 in a controller kernel (as ``control/_bsmc_kernel.py`` once had), of
Eq. 8 in the plant or the log, of Eq. 9–10 or 11–12 in a kernel, a class or a controller, of the
controller's actuator terms of Eq. 15–16 (κ_i = β A_i / V_i, F1, F2, the floored ξ_i) in a
controller kernel or in ``ArmActuators`` (both once had their own); and a docs table that names a
home the law is not in.
"""

from __future__ import annotations

import functools
import io
import re
import tokenize
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE_DIRS = ("hydroarm", "actuators", "control", "viz", "urdf")

_ID = r"(?:self\s\.\s)?"  # an optional ``self.`` before a name
_TERM = r"[\w\s.\[\]+]{0,30}?"  # an indexed or dotted prefix (``prm [ b + act .``, ``act .``)
_FACTOR = r"\w+(?:\s\[\s\w+\s\])?"  # a name, maybe indexed (``k1``, ``k1 [ i ]``)
_A1 = r"(?:a1|A1|area_1|I_A1)"
_A2 = r"(?:a2|A2|area_2|I_A2)"
_A = r"(?:a1|A1|area_1|I_A1|a2|A2|area_2|I_A2|area|displacement)"
#: law (as in the docs table) → tell-tale pattern over the normalised code
PATTERNS = {
    "hinge length": rf"\b2(?:\.0)?\s\*\s{_ID}d1\s\*\s{_ID}d2\s\*\s(?:math|np)\s\.\scos\b",
    "hinge Jacobian": rf"-\s{_ID}d1\s\*\s{_ID}d2\s\*\s(?:math|np)\s\.\ssin\b",
    "actuator force": r"\b(?:a1|A1|area_1|_a1|I_A1)\b(?:\s\])?\s\*\s[^-=]{1,60}?\s-\s[\w\s.\[\]+]{0,40}?"
                      r"\b(?:a2|A2|area_2|_a2|I_A2)\b(?:\s\])?\s\*\s(?:np\s\.\sasarray\s\(\s)?(?:p|x)\w*\b",
    "chamber volume": r"\b(?:V0\w*|v0\w*|I_V0\d|dead_volume\w*)\b(?:\s\])?\s\+\s(?:\w+\s\*\s)?"
                      r"(?:\(\s\w+\sif\s\w+\s>\s0|np\s\.\smaximum\b|max\s\()",
    "net inflow": r"-\s[\w\s.\[\]+]{0,30}?\b(?:a1|A1|area_1)\b(?:\s\])?\s\*\s(?:yd|ydot)\w*\s-\sleak\b",
    "pressure rate": r"\b(?:beta|bulk_modulus)\s/\s(?:vol\w*|V\d|v\d|np\s\.\sasarray\s\(\svol)",
    "chamber 1 edge": r"\bps\s-\s(?:np\s\.\sasarray\s\(\s)?p1\b",
    "chamber 2 edge": r"\bps\s-\s(?:np\s\.\sasarray\s\(\s)?p2\b",
    "orifice root": r"\b45(?:\.0)?\s(?:\*\s\w+\s)?-\s18(?:\.0)?\s\*",
    "valve factor": r"\bsqrt\s\(\s(?:max|np\s\.\smaximum)\s\(",
    "oil stiffness": rf"\b(?:beta|bulk_modulus|G_BETA)\b(?:\s\])?\s\*\s{_TERM}\b{_A}\b(?:\s\])?\s/\s",
    "velocity coefficient": rf"\(\s{_FACTOR}\s\*\s{_TERM}\b{_A1}\b(?:\s\])?\s\+\s{_FACTOR}\s\*\s{_TERM}\b{_A2}\b"
                            r"(?:\s\])?\s\)\s\*",
    "command coefficient": rf"\*\s(?:xi1|xi_1)\b[^\n]{{0,80}}?\s\+\s{_FACTOR}\s\*\s(?:xi2|xi_2)\b",
}


def normalised_code(text: str) -> str:
    """The code of a Python source with strings and comments removed, one line per logical
    line, tokens separated by single spaces."""
    lines, line = [], []
    skip = {tokenize.COMMENT, tokenize.STRING, tokenize.NL, tokenize.INDENT, tokenize.DEDENT,
            tokenize.ENCODING, tokenize.ENDMARKER}
    fstring = {getattr(tokenize, n) for n in ("FSTRING_START", "FSTRING_MIDDLE", "FSTRING_END") if hasattr(tokenize, n)}
    for tok in tokenize.generate_tokens(io.StringIO(text).readline):
        if tok.type == tokenize.NEWLINE:
            lines.append(" ".join(line))
            line = []
        elif tok.type not in skip and tok.type not in fstring:
            line.append(tok.string)
    lines.append(" ".join(line))
    return "\n".join(lines)


def package_files(root: Path = ROOT):
    for d in PACKAGE_DIRS:
        yield from sorted((root / d).rglob("*.py"))


@functools.cache
def homes(root: Path = ROOT) -> dict[str, set[str]]:
    """law → the package files (relative to ``root``) whose code matches its pattern."""
    found: dict[str, set[str]] = {law: set() for law in PATTERNS}
    for path in package_files(root):
        code = normalised_code(path.read_text(encoding="utf-8"))
        for law, pattern in PATTERNS.items():
            if re.search(pattern, code):
                found[law].add(path.relative_to(root).as_posix())
    return found


def documented_homes() -> dict[str, tuple[str, str]]:
    """law → (file, function) from the table in docs/architecture.md."""
    text = (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")
    rows = re.findall(r"^\| ([^|]+?) \| [^|]+ \| `([^`]+\.py)` \| `(\w+)` \|$", text, re.M)
    return {law: (path, func) for law, path, func in rows}


def test_the_docs_table_names_every_law():
    assert set(documented_homes()) == set(PATTERNS)


@pytest.mark.parametrize("law", sorted(PATTERNS))
def test_each_law_is_written_in_its_home_only(law):
    path, func = documented_homes()[law]
    assert homes()[law] == {path}, f"{law}: written in {sorted(homes()[law])}, documented home {path}"
    assert re.search(rf"^@njit\(cache=True[^)]*\)\ndef {func}\(", (ROOT / path).read_text(), re.M), (
        f"{law}: {path} has no compiled scalar {func}()")


def test_the_patterns_find_a_copy_written_by_hand():
    """Each pattern matches the hand-written forms the package used before its laws were shared
    (so a copy added again would be found), and none matches the others' homes."""
    copies = {
        "hinge length": "L = math.sqrt(d1 * d1 + d2 * d2 + 2.0 * d1 * d2 * math.cos(qi))",
        "hinge Jacobian": "return L - prm[b + I_D0], -d1 * d2 * math.sin(qi) / L",
        "actuator force": "tau[i] = ja * (prm[b + I_A1] * p[2 * i] - prm[b + I_A2] * p[2 * i + 1])",
        "chamber volume": "v1 = prm[b + I_V01] + a1 * (w1 if w1 > 0.0 else 0.0)",
        "net inflow": "n1 = q1 - a1 * yd - leak - prm[b + I_CEX1] * (p1 - pr)",
        "pressure rate": "r = fluid.bulk_modulus / np.asarray(volume, dtype=float) * n",
        "chamber 1 edge": "f2p = k1 * kq * math.sqrt(max(ps - p1, floor))",
        "chamber 2 edge": "f2n = k2 * kq * math.sqrt(max(ps - p2, floor))",
        "orifice root": "laminar = np.sqrt(pt) * s * (45.0 - 18.0 * s2 + 5.0 * s2 * s2) / 32.0",
        "valve factor": "xi = kq * np.sqrt(np.maximum(p2 - pr, floor))",
        "oil stiffness": "k1 = beta * a1 / v1",
        "velocity coefficient": "f1 = -(k1 * a1 + k2 * a2) * ja",
        "command coefficient": "F2[i] = k1[i] * xi1 + k2[i] * xi2",
    }
    more = {"actuator force": ["return self._a1 * p[0::2] - self._a2 * p[1::2]",
                               "x3 = prm[b + I_A1] * x[6 + 2 * i] - prm[b + I_A2] * x[7 + 2 * i]",
                               "return self.area_1 * np.asarray(p1, float) - self.area_2 * np.asarray(p2, float)"],
            "hinge length": ["return np.sqrt(d1 * d1 + d2 * d2 - 2.0 * d1 * d2 * np.cos(np.pi - q3))"],
            "chamber volume": ["vol = self.dead_volume + np.maximum(np.asarray(swept, dtype=float), 0.0)"],
            "valve factor": ["return kq * math.sqrt(max(drop_1(positive, p1, ps, pr), floor))"],
            "oil stiffness": ["k2[i] = beta * act.area_2 / v2",
                              "k1 = prm[act.G_BETA] * prm[b + act.I_A1] / v1",
                              "kappa = self.fluid.bulk_modulus * act.displacement / vol"],
            "velocity coefficient": ["F1[i] = -(k1[i] * act.area_1 + k2[i] * act.area_2) * ja[i]",
                                     "return (k1 * a1 + k2 * a2) * ja * ja"],
            "command coefficient": ["f2p = k1 * xi_1(True, p1, ps, pr, kq, floor) + k2 * xi_2(True, p2, ps, pr, kq, "
                                    "floor)"]}
    # a hand-written ξ on the supply edge is both laws (the floored root of that edge's drop)
    both = {"chamber 1 edge": {"valve factor"}, "chamber 2 edge": {"valve factor"}}
    for law, line in copies.items():
        for text in [line, *more.get(law, [])]:
            code = normalised_code(text)
            assert re.search(PATTERNS[law], code), (law, text)
            others = {o for o in PATTERNS if o != law and re.search(PATTERNS[o], code)}
            assert others <= both.get(law, set()), (law, text, others)
