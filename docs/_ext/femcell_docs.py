"""The book's generated parts, as Sphinx directives and one role (none runs a solver).

* ``{results-table} NAME.json``: a measurement table from ``benchmarks/results/NAME.json``
  (``tools/results_tables.py``: the table, when/where/how it was measured).
* ``{scene-keys}`` with ``:part: keys|presets|physical``: every scene key with its type, default
  and range (``tools/scene_keys.py``, from the scene schema).
* ``{gallery-picture} NAME``: a demo's picture from ``docs/gallery/``, or a note that it is not
  drawn yet.
* ``{bundled-scenes}``: the bundled scenes and their descriptions.
* ``{package-layout}``: every module of the package with its docstring's first sentence.
* ``{cli-help}``: ``femcell --help`` and every command's ``--help``, from the CLI's own parser.
* ``{femcell-toctree}`` with ``:rest-of: FOLDER/``: a toctree that also lists the folder's
  other pages, so a page added to the folder joins the book without an edit here.
* ``femcell-api`` (reST, inside ``{eval-rst}``): autodoc of every name in ``femcell.__all__``,
  grouped as in the agreed API; a name in no group lands under "Other", so nothing exported is
  left out.
* ``{paper-eq}`eq:front```: the paper's equation number, "(7a)", from
  ``docs/theory/paper_equations.json`` (``tools/paper_equations.py``), with the label as title.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
from pathlib import Path

from docutils import nodes
from docutils.parsers.rst import Directive, directives
from docutils.statemachine import StringList
from sphinx.directives.other import TocTree
from sphinx.util.docutils import SphinxDirective

DOCS = Path(__file__).resolve().parents[1]
ROOT = DOCS.parent
RESULTS = ROOT / "benchmarks" / "results"

#: The agreed groups of the top-level API (coord PLAN "Agreed public API"); names femcell
#: exports that are in no group are listed under "Other".
API_GROUPS = (
    (
        "Scenes",
        (
            "Scene",
            "SceneError",
            "load_scene",
            "save_scene",
            "bundled_scenes",
            "scene_from_physical",
            "PhysicalParameters",
            "compressibility_number",
        ),
    ),
    (
        "Running",
        ("Simulation", "run", "StepReport", "RunObserver", "AcceptedStep", "quiet_compilers"),
    ),
    ("Results", ("RunResult", "Profiles", "load", "plot_profiles", "plot_series")),
    (
        "Studies",
        (
            "choking_threshold",
            "ThresholdResult",
            "max_flux",
            "MaxFlux",
            "FluxStudy",
            "quasi_steady_branch",
            "QuasiSteadyBranch",
            "travelling_wave",
            "WaveParams",
            "WaveResult",
            "wave_branch",
            "WaveBranch",
            "strip_for",
            "phase_diagram",
            "PhaseResult",
            "sweep",
            "SweepResult",
            "stability",
            "StabilityResult",
        ),
    ),
    (
        "The reduced model",
        ("front_table", "FrontTable", "bulge_table", "BulgeTable", "run_reduced", "infer_flux"),
    ),
    ("Closed forms", ("rigid_pressure", "rigid_bubble_radius", "film_factor")),
    ("Slab", ("surface_deflection", "Slab", "MeshParams", "create_mesh", "Model")),
)


def _parse_markdown(
    directive: SphinxDirective, text: str, titles: bool = False
) -> list[nodes.Node]:
    """``text`` parsed in the page's own parser (MyST Markdown on .md pages)."""
    container = nodes.container()
    directive.state.nested_parse(StringList(text.splitlines()), 0, container, match_titles=titles)
    return container.children


class ResultsTable(SphinxDirective):
    """``{results-table} NAME.json``; ``:notitle:`` leaves out the bold title; ``:columns: a;
    b`` shows only those columns (named as in the file, separated by semicolons)."""

    required_arguments = 1
    option_spec = {"notitle": directives.flag, "columns": directives.unchanged}

    def run(self) -> list[nodes.Node]:
        import results_tables

        path = RESULTS / self.arguments[0]
        self.env.note_dependency(str(path))
        try:
            columns = [c.strip() for c in self.options.get("columns", "").split(";") if c.strip()]
            text = results_tables.render(
                path, title="notitle" not in self.options, columns=columns or None
            )
        except results_tables.ResultsError as exc:
            raise self.error(str(exc)) from exc
        box = nodes.container(classes=["femcell-results"])
        box.extend(_parse_markdown(self, text))
        return [box]


class SceneKeys(SphinxDirective):
    """``{scene-keys}``; ``:part: keys`` (default), ``presets`` or ``physical``."""

    option_spec = {"part": lambda arg: directives.choice(arg, ("keys", "presets", "physical"))}

    def run(self) -> list[nodes.Node]:
        import scene_keys

        part = self.options.get("part", "keys")
        for path in (ROOT / "femcell" / "config").glob("*.py"):
            self.env.note_dependency(str(path))
        render = {
            "keys": scene_keys.keys_markdown,
            "presets": scene_keys.presets_markdown,
            "physical": scene_keys.physical_markdown,
        }[part]
        return _parse_markdown(self, render(), titles=part == "keys")


class GalleryPicture(SphinxDirective):
    """``{gallery-picture} NAME``: docs/gallery/NAME.png if ``make gallery`` has drawn it, else
    a note saying how to draw it (a missing picture is a fact to show, not a broken build)."""

    required_arguments = 1
    option_spec = {"alt": directives.unchanged}

    def run(self) -> list[nodes.Node]:
        name = self.arguments[0]
        picture = DOCS / "gallery" / f"{name}.png"
        self.env.note_dependency(str(picture))
        if picture.is_file():
            alt = self.options.get("alt", name).replace('"', "'")
            text = f'```{{image}} /gallery/{name}.png\n:alt: "{alt}"\n:width: 100%\n```'
        else:
            text = (
                "```{note}\nThis picture is not in the gallery yet: `make gallery` (or "
                f"`.venv/bin/python tools/gallery.py {name}`) runs the demo and puts it at "
                f"`docs/gallery/{name}.png`.\n```"
            )
        return _parse_markdown(self, text)


class BundledScenes(SphinxDirective):
    """``{bundled-scenes}``: the bundled scenes with their descriptions, from the scene files."""

    def run(self) -> list[nodes.Node]:
        import femcell

        rows = ["| scene | what |", "|---|---|"]
        for name in femcell.bundled_scenes():
            self.env.note_dependency(str(ROOT / "femcell" / "scenes" / f"{name}.toml"))
            description = femcell.load_scene(name).description.replace("|", "\\|")
            rows.append(f"| `{name}` | {description} |")
        return _parse_markdown(self, "\n".join(rows))


class PackageLayout(SphinxDirective):
    """``{package-layout}``: every module of femcell/ with the first line of its docstring,
    read with ast (nothing imported), so the listing follows the package as it is."""

    def run(self) -> list[nodes.Node]:
        import ast

        package = ROOT / "femcell"
        rows = ["| module | what |", "|---|---|"]
        for path in sorted(package.rglob("*.py")):
            self.env.note_dependency(str(path))
            doc = ast.get_docstring(ast.parse(path.read_text())) or ""
            first = " ".join(doc.strip().split("\n\n")[0].split()).replace("|", "\\|")
            name = path.relative_to(ROOT).as_posix()
            rows.append(f"| `{name}` | {first} |")
        return _parse_markdown(self, "\n".join(rows))


class CliHelp(SphinxDirective):
    """``{cli-help}``: the help of ``femcell`` and of each command, as literal blocks."""

    def run(self) -> list[nodes.Node]:
        from femcell import cli

        os.environ["COLUMNS"] = "100"  # argparse wraps to the terminal; fix it for the book
        parser = cli.build_parser()
        out: list[nodes.Node] = [nodes.literal_block(text=parser.format_help(), language="text")]
        subparsers = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
        for name, sub in subparsers.choices.items():
            section = nodes.section(ids=[f"femcell-{name}"])
            section += nodes.title(text=f"femcell {name}")
            section += nodes.literal_block(text=sub.format_help(), language="text")
            out.append(section)
        return out


class FemcellApi(Directive):
    """reST ``.. femcell-api::``: autodoc of every name in ``femcell.__all__``, grouped."""

    def run(self) -> list[nodes.Node]:
        import femcell

        exported = [n for n in femcell.__all__ if not n.startswith("_")]
        groups = [(title, [n for n in names if n in exported]) for title, names in API_GROUPS]
        grouped = {n for _, names in groups for n in names}
        groups.append(("Other", [n for n in exported if n not in grouped]))
        lines: list[str] = []
        for title, names in groups:
            if not names:
                continue
            lines += [title, "-" * len(title), ""]
            for name in names:
                lines += _autodoc_lines(femcell, name) + [""]
        container = nodes.container()
        self.state.nested_parse(StringList(lines), 0, container, match_titles=True)
        return container.children


class FolderTocTree(TocTree):
    """``{femcell-toctree}``: a toctree whose ``:rest-of: guide/`` option appends, after the
    entries listed, every other page in that folder (in name order), so a page another helper
    adds is in the book at once and no toctree lists a missing page. Sphinx's own ``:glob:``
    warns when a pattern matches nothing, which breaks the -W build once every page is listed."""

    option_spec = {**TocTree.option_spec, "rest-of": directives.unchanged}

    def parse_content(self, toctree):
        result = super().parse_content(toctree)
        prefix = self.options.get("rest-of")
        if prefix:
            listed = set(toctree["includefiles"])
            for doc in sorted(self.env.found_docs):
                if doc.startswith(prefix) and doc not in listed and doc != self.env.docname:
                    toctree["entries"].append((None, doc))
                    toctree["includefiles"].append(doc)
        return result


def _autodoc_lines(package, name: str) -> list[str]:
    """The autodoc directive for one exported name (class, function or module data)."""
    obj = getattr(package, name)
    if isinstance(obj, type):
        return [f".. autoclass:: femcell.{name}", "   :members:"]
    if callable(obj):
        return [f".. autofunction:: femcell.{name}"]
    return [f".. py:data:: femcell.{name}", f"   :value: {obj!r}"]


def _paper_equations() -> dict[str, str]:
    return json.loads((DOCS / "theory" / "paper_equations.json").read_text())["equations"]


def paper_eq_role(name, rawtext, text, lineno, inliner, options=None, content=()):
    """``{paper-eq}`eq:front``` -> "(7a)" with the label as its title; unknown label: error."""
    label = text.strip()
    numbers = _paper_equations()
    if label not in numbers:
        msg = inliner.reporter.error(f"paper-eq: no equation labelled {label!r} in the paper")
        return [inliner.problematic(rawtext, rawtext, msg)], [msg]
    node = nodes.abbreviation(text=f"({numbers[label]})", explanation=label)
    return [node], []


def _quiet_import_femcell(app) -> None:
    """Import femcell's light parts once, so form-compiler chatter never reaches the log."""
    with contextlib.redirect_stdout(io.StringIO()):
        import femcell  # noqa: F401


def setup(app):
    app.add_directive("results-table", ResultsTable)
    app.add_directive("scene-keys", SceneKeys)
    app.add_directive("cli-help", CliHelp)
    app.add_directive("bundled-scenes", BundledScenes)
    app.add_directive("gallery-picture", GalleryPicture)
    app.add_directive("package-layout", PackageLayout)
    app.add_directive("femcell-api", FemcellApi)
    app.add_directive("femcell-toctree", FolderTocTree)
    app.add_role("paper-eq", paper_eq_role)
    app.connect("builder-inited", _quiet_import_femcell)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
