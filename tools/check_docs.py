"""Open the built book in headless Chromium and screenshot pages (``make check-docs``).

    .venv/bin/python tools/check_docs.py docs/_build/html docs/_build/screenshots [PAGE ...]

Default pages: the index, a gallery page and a theory page (math). Each screenshot is taken by
Debian's ``chromium`` in headless mode with a fresh, empty profile, no network services and no
sandbox (as root in containers), after a virtual-time budget that lets MathJax typeset. A
screenshot that is missing, tiny or nearly one colour (a blank or error page) fails the check;
the PNGs are for a person to look at.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from PIL import Image

PAGES = ("index.html", "gallery/fig7_rinit_sweep.html", "theory/model.html")
WINDOW = (1400, 1800)
FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--hide-scrollbars",
    "--virtual-time-budget=8000",
)


def chromium() -> str:
    """The Chromium executable (Debian's package installs ``chromium``)."""
    for name in ("chromium", "chromium-browser"):
        if path := shutil.which(name):
            return path
    raise SystemExit("check-docs: no chromium on PATH (Debian: apt-get install chromium)")


def screenshot(browser: str, page: Path, png: Path, timeout: float = 120) -> None:
    """One page into ``png`` with a new empty profile."""
    with tempfile.TemporaryDirectory(prefix="femcell-chromium-") as profile:
        cmd = [
            browser,
            *FLAGS,
            f"--user-data-dir={profile}",
            f"--window-size={WINDOW[0]},{WINDOW[1]}",
            f"--screenshot={png}",
            page.resolve().as_uri(),
        ]
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    if proc.returncode != 0 or not png.is_file():
        raise SystemExit(f"check-docs: chromium failed on {page}:\n{proc.stderr[-2000:]}")


def looks_rendered(png: Path) -> str | None:
    """None if the screenshot shows a page; else why not."""
    with Image.open(png) as img:
        small = img.convert("RGB").resize((140, 180))
    colours = small.getcolors(maxcolors=140 * 180)
    if colours is None:
        return None
    top = max(count for count, _ in colours)
    if top > 0.97 * 140 * 180:
        return "nearly one colour: a blank page?"
    if len(colours) < 20:
        return f"only {len(colours)} colours"
    return None


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("html", type=Path, help="the built book (docs/_build/html)")
    ap.add_argument("out", type=Path, help="where the screenshots go")
    ap.add_argument("pages", nargs="*", default=list(PAGES), help="pages relative to html")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    browser, failed = chromium(), 0
    for name in args.pages:
        page = args.html / name
        if not page.is_file():
            print(f"check-docs: {page} missing (make docs first)", file=sys.stderr)
            failed += 1
            continue
        png = args.out / (name.replace("/", "_").removesuffix(".html") + ".png")
        screenshot(browser, page, png)
        problem = looks_rendered(png)
        status = f"FAILED: {problem}" if problem else "ok"
        failed += bool(problem)
        with Image.open(png) as img:
            size = f"{img.width}x{img.height}"
        print(f"{png}: {size}, {png.stat().st_size / 1024:.0f} kB, {status}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
