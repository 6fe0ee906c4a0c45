"""Print the set-up steps of a Dockerfile as a shell script, to run them outside Docker.

The Dockerfile stays the one description of femcell's set-up; ``make test-debian12`` and
``make test-debian13`` run its steps inside a debootstrap root through this script:

    python3 docker/dockerfile_steps.py docker/Dockerfile --build-arg DEBIAN_RELEASE=trixie

ARG and ENV become exported variables, WORKDIR a ``cd``, RUN a ``/bin/sh -ec`` command (as
Docker runs it). COPY is checked to target the WORKDIR and then left out: the caller has put a
clone of the repository there. FROM, CMD and comments are left out. Anything else is an error,
so a new kind of instruction cannot be skipped unnoticed.
"""

from __future__ import annotations

import argparse
import shlex
import sys

SKIPPED = {"FROM", "CMD", "LABEL"}


def logical_lines(text: str) -> list[str]:
    """Join backslash-continued lines and drop comments and blank lines."""
    lines, current = [], ""
    for raw in text.splitlines():
        stripped = raw.strip()
        if not current and (not stripped or stripped.startswith("#")):
            continue
        if stripped.startswith("#"):  # a comment inside a continued instruction
            continue
        if stripped.endswith("\\"):
            current += stripped[:-1] + " "
            continue
        lines.append(current + stripped)
        current = ""
    if current:
        lines.append(current)
    return lines


def env_assignments(args: str) -> list[tuple[str, str]]:
    """``K=V K2=V2`` (the only ENV form femcell's Dockerfile uses)."""
    pairs = []
    for word in shlex.split(args):
        if "=" not in word:
            raise ValueError(f"ENV {args!r}: use the K=V form")
        key, value = word.split("=", 1)
        pairs.append((key, value))
    return pairs


def steps(text: str, build_args: dict[str, str]) -> list[str]:
    """The shell lines that reproduce the Dockerfile's set-up."""
    out, workdir = ["set -e"], "/"
    for line in logical_lines(text):
        word, _, rest = line.partition(" ")
        word, rest = word.upper(), rest.strip()
        if word in SKIPPED:
            continue
        if word == "ARG":
            key, _, default = rest.partition("=")
            out.append(f"export {key}={shlex.quote(build_args.get(key, default))}")
        elif word == "ENV":
            out += [f"export {k}={shlex.quote(v)}" for k, v in env_assignments(rest)]
        elif word == "WORKDIR":
            workdir = rest
            out.append(f"mkdir -p {shlex.quote(rest)} && cd {shlex.quote(rest)}")
        elif word == "COPY":
            dest = shlex.split(rest)[-1]
            if dest not in (".", "./") and dest.rstrip("/") != workdir.rstrip("/"):
                raise ValueError(f"COPY {rest!r}: only copies into the WORKDIR are supported")
            out.append(f"# COPY {rest}: the clone is already in {workdir}")
        elif word == "RUN":
            if rest.startswith("["):
                raise ValueError(f"RUN {rest!r}: use the shell form")
            out.append(f"echo {shlex.quote('== RUN ' + rest)}")
            out.append(f"/bin/sh -ec {shlex.quote(rest)}")
        else:
            raise ValueError(f"unsupported Dockerfile instruction {word}")
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dockerfile")
    parser.add_argument("--build-arg", action="append", default=[], metavar="KEY=VALUE")
    args = parser.parse_args(argv)
    build_args = dict(a.split("=", 1) for a in args.build_arg)
    with open(args.dockerfile, encoding="utf-8") as f:
        text = f.read()
    try:
        print("\n".join(steps(text, build_args)))
    except ValueError as err:
        print(f"{args.dockerfile}: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
