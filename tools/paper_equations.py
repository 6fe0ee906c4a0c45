"""The paper's equation numbers, computed from its LaTeX source, for the book's theory pages.

    .venv/bin/python tools/paper_equations.py ../shared/paper/soft-hele-shaw-cell.tex \
        --out docs/theory/paper_equations.json

The paper (revtex4-2, prfluids) numbers equations consecutively: each ``equation`` and each line
of a ``gather``/``align`` takes the next number (unless ``\\nonumber``/``\\notag`` or starred), a
``subequations`` block takes one number whose lines are a, b, ...; after ``\\appendix`` the
numbers restart as A1, A2, ... (one appendix). Inner ``gathered``/``pmatrix``/... lines are not
numbered. The JSON maps each ``eq:`` label to its number; the book's ``{paper-eq}`` role reads
it, so a page writes ``{paper-eq}`eq:front``` and shows "(7a)" with the label beside it. The
source is not part of this repository, hence the committed JSON.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

NUMBERED = {"equation", "gather", "align", "multline", "eqnarray"}
TOKENS = re.compile(
    r"\\begin\{(?P<begin>[a-zA-Z*]+)\}|\\end\{(?P<end>[a-zA-Z*]+)\}"
    r"|\\label\{(?P<label>[^}]*)\}|(?P<newline>\\\\)|(?P<appendix>\\appendix\b)"
    r"|(?P<nonumber>\\nonumber\b|\\notag\b)|(?P<comment>(?<!\\)%[^\n]*)"
)


class _Counter:
    """Equation numbering state: the running number, the prefix, the subequations letters."""

    def __init__(self) -> None:
        self.n, self.prefix = 0, ""
        self.parent: str | None = None  # the number of the open subequations block
        self.letter = 0

    def next(self) -> str:
        if self.parent is not None:
            self.letter += 1
            return f"{self.parent}{chr(ord('a') + self.letter - 1)}"
        self.n += 1
        return f"{self.prefix}{self.n}"

    def open_block(self) -> str:
        self.n += 1
        self.parent, self.letter = f"{self.prefix}{self.n}", 0
        return self.parent


def equation_numbers(tex: str) -> dict[str, str]:
    """``eq:`` label -> the number the compiled paper shows."""
    count, labels = _Counter(), {}
    stack: list[str] = []  # open environments
    line_labels: list[str] = []  # labels of the current numbered line
    numbered_line = True

    def close_line() -> None:
        nonlocal line_labels, numbered_line
        number = count.next() if numbered_line else None
        for label in line_labels:
            labels[label] = number or "(unnumbered)"
        line_labels, numbered_line = [], True

    def in_numbered_top() -> bool:  # inside a numbered env, not in an inner one
        return bool(stack) and stack[-1] in NUMBERED

    for m in TOKENS.finditer(tex):
        if m.group("comment"):
            continue
        if m.group("appendix"):
            count.n, count.prefix = 0, "A"
        elif env := m.group("begin"):
            if env == "subequations":
                count.open_block()
            stack.append(env)
            if env in NUMBERED:
                line_labels, numbered_line = [], True
        elif env := m.group("end"):
            if stack and stack[-1] == env:
                stack.pop()
            if env in NUMBERED:
                close_line()
            elif env == "subequations":
                count.parent = None
        elif label := m.group("label"):
            if not label.startswith("eq:"):
                continue
            if in_numbered_top():
                line_labels.append(label)
            elif stack and stack[-1] == "subequations":
                labels[label] = count.parent or "?"
            elif any(e in NUMBERED for e in stack):  # a label inside an inner env
                line_labels.append(label)
        elif m.group("newline") and in_numbered_top() and stack[-1] != "equation":
            close_line()
        elif m.group("nonumber") and any(e in NUMBERED for e in stack):
            numbered_line = False
    return labels


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("tex", type=Path)
    ap.add_argument("--out", type=Path, help="write the JSON here (default: print it)")
    args = ap.parse_args(argv)
    numbers = equation_numbers(args.tex.read_text())
    text = json.dumps({"source": args.tex.name, "equations": numbers}, indent=1) + "\n"
    if args.out:
        args.out.write_text(text)
    else:
        print(text, end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
