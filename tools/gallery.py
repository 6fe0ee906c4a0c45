"""The book's gallery: run every figure demo with --fast and keep a small copy of its picture.

    .venv/bin/python tools/gallery.py [--reuse] [DEMO ...]      # make gallery GALLERY_ARGS=...

Each demo writes ``out/gallery/<demo>/<demo>.png``; a copy at most 1400 pixels wide, quantised
to 256 colours (plots have few), goes to ``docs/gallery/<demo>.png`` (well under 200 kB), where
the demo's gallery page (``docs/gallery/<demo>.md``, its ``{gallery-picture}``) shows it. A demo
that fails stops the run: its picture is not replaced. Look at each picture before committing it.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

from PIL import Image

ROOT = Path(__file__).resolve().parents[1]
WIDTH = 1400


def shrink(src: Path, dst: Path) -> Path:
    with Image.open(src) as img:
        img = img.convert("RGB")
        if img.width > WIDTH:
            img = img.resize((WIDTH, round(img.height * WIDTH / img.width)), Image.LANCZOS)
        img.quantize(256).save(dst, optimize=True)
    return dst


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("demos", nargs="*", help="demo names (default: every demos/fig*.py)")
    ap.add_argument("--reuse", action="store_true", help="reuse the demos' finished runs")
    args = ap.parse_args()
    names = args.demos or sorted(p.stem for p in (ROOT / "demos").glob("fig*.py"))
    (ROOT / "docs" / "gallery").mkdir(parents=True, exist_ok=True)
    for name in names:
        out = ROOT / "out" / "gallery" / name
        cmd = [sys.executable, str(ROOT / "demos" / f"{name}.py"), "--fast", "--out", str(out)]
        subprocess.run(cmd + (["--reuse"] if args.reuse else []), check=True)
        dst = shrink(out / f"{name}.png", ROOT / "docs" / "gallery" / f"{name}.png")
        print(f"{dst}: {dst.stat().st_size / 1024:.0f} kB")


if __name__ == "__main__":
    main()
