"""A phase diagram's point on a worker: one real tiny run resumed from its checkpoint
(femcell.studies.phase.runner)."""

from __future__ import annotations

import numpy as np
import pytest

from femcell.config.toml_io import load_scene


def test_a_point_with_a_checkpoint_is_resumed_not_restarted(tmp_path):
    from femcell.io.output import SERIES_COLUMNS
    from femcell.io.results import load_checkpoint, read_csv
    from femcell.studies.phase import read_point, run_point

    short = load_scene("choke", ["numerics.h_surface=0.2", "stopping.t_end=0.05"])
    longer = short.replace({"stopping.t_end": 0.1})
    d = tmp_path / "p"
    assert run_point(short.to_dict(), str(d))["outcome"] == "t_end"
    assert read_point(d, longer) is None  # t_end extended: not finished for the longer scene
    # Mark the first row, in series.csv and in the checkpoint's copy of the rows (from which a
    # resume restores the CSVs): a resume keeps the rows up to the checkpoint, a new run
    # rewrites them.
    text = (d / "series.csv").read_text().splitlines()
    head, first = text[0].split(","), text[1].split(",")
    first[head.index("b_min")] = "0.123456"
    (d / "series.csv").write_text("\n".join([text[0], ",".join(first), *text[2:]]) + "\n")
    ck = load_checkpoint(d)
    ck["rows_series"][0, SERIES_COLUMNS.index("b_min")] = 0.123456
    np.savez(d / "checkpoint.npz", **ck)
    row = run_point(longer.to_dict(), str(d))
    assert row["outcome"] == "t_end" and row["t_final"] == pytest.approx(0.1)
    series = read_csv(d / "series.csv")
    assert series["b_min"][0] == 0.123456 and series["t"][-1] == pytest.approx(0.1)
    assert read_point(d, longer)["t_final"] == pytest.approx(0.1)
