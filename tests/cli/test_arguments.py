"""Argument types that refuse a bad value when it is parsed, and argparse's refusals in one line."""

from __future__ import annotations

import argparse
import os

import pytest

from femcell.cli import arguments, main


@pytest.mark.parametrize(
    "kind, good, bad",
    [
        (arguments.finite, {"-2.5": -2.5, "0": 0.0}, ["nan", "inf", "-inf", "x", ""]),
        (arguments.positive, {"1e-9": 1e-9}, ["0", "-1", "nan", "1e999"]),
        (arguments.nonnegative, {"0": 0.0, "3": 3.0}, ["-1e-300", "nan"]),
        (arguments.fraction, {"0.002": 0.002}, ["0", "1", "nan", "-0.5", "2"]),
        (arguments.count, {"1": 1, "7": 7}, ["0", "-3", "2.5", "x"]),
        (arguments.workers, {"2": 2}, ["0", "-1", str(10**6)]),
    ],
)
def test_numbers(kind, good, bad):
    for text, value in good.items():
        assert kind(text) == value
    for text in bad:
        with pytest.raises(argparse.ArgumentTypeError, match=r"^must be .*, got "):
            kind(text)


def test_paths(tmp_path):
    (tmp_path / "afile").write_text("x")
    assert arguments.new_file(str(tmp_path / "p.csv")) == tmp_path / "p.csv"
    assert arguments.out_dir(str(tmp_path / "new" / "deeper")) == tmp_path / "new" / "deeper"
    assert not (tmp_path / "new").exists()  # checked, not made
    refusals = {
        arguments.new_file: [str(tmp_path / "missing" / "p.csv"), str(tmp_path), ""],
        arguments.out_dir: ["", " ", str(tmp_path / "afile"), str(tmp_path / "afile" / "x")],
        arguments.run_dir: [str(tmp_path), str(tmp_path / "afile"), str(tmp_path / "nope")],
    }
    for kind, texts in refusals.items():
        for text in texts:
            with pytest.raises(argparse.ArgumentTypeError):
                kind(text)
    assert sorted(os.listdir(tmp_path)) == ["afile"]  # the write probes left nothing


def test_unwritable_folder_is_refused():
    """/proc takes no new entries (even as root): only trying shows it."""
    with pytest.raises(argparse.ArgumentTypeError, match=r"cannot write in /proc"):
        arguments.out_dir("/proc/femcell-out")


def test_argparse_refusals_are_one_line(tmp_path, capsys):
    """Used to: argparse printed its usage block before the error (three lines or more)."""
    for name in arguments.RUN_MARKERS:  # a run directory, so that --format is what is refused
        (tmp_path / name).write_text("")
    assert main(["export", str(tmp_path), "--format", "stl"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("femcell export: error: argument --format: invalid choice: 'stl'")
    assert len(err.splitlines()) == 1
    assert main([]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
