"""The front band: the slab's refined surface layer kept only around the front, rebuilt as the
front moves (``numerics.front_band``, :func:`femcell.coupling.model.band_for`).

Before each step the engine asks :meth:`FrontBand.due` whether the front came too close to an
end of its band (checked before a step, so that a run resumed from a checkpoint moves it at the
same state); if so :meth:`FrontBand.rebuild` builds the model on the band around the front.
Every band's mesh has the same bottom vertices (:mod:`femcell.fem.mesh`), so the film's line is
the same: the film unknowns and every film-side array (ledger, pinch watch, events) stay as
they are, and the step controller keeps its state; the engine solves the slab part of each
vector it keeps anew from its state's load (:meth:`femcell.stepping.engine.Stepper.move_band`).

:class:`FrontBand` also counts the rebuilds, their wall time and the slab sizes the run went
through, for the checkpoint and the summary (:mod:`femcell.stepping.summary`).
"""

from __future__ import annotations

import logging
import time

import numpy as np

from ..coupling.model import Model, band_for, band_moves

__all__ = ["LINE_ROUND_OFF", "FrontBand"]

#: The film nodes of two front bands may differ by this much (slab thicknesses): the mesh
#: vertices on the bottom are the same (tests/stepping/test_band.py), but dolfinx tabulates the
#: P2 node coordinates through each cell's geometry map, which leaves ~1e-18 at the axis r = 0.
LINE_ROUND_OFF = 1e-14
#: "band moved to [r0, r1]" lines: INFO, shown by ``femcell run --verbose`` only.
_log = logging.getLogger(__name__)


class FrontBand:
    """Where the front band goes and what its rebuilds cost (restartable).

    Args:
        model: The run's model at the start.
    """

    def __init__(self, model: Model):
        self.rebuilds, self.rebuild_s = 0, 0.0
        self.slab_dofs = {model.slab.num_dofs}

    @staticmethod
    def due(model: Model, R: float, dR: float) -> tuple[float, float] | None:
        """The band to rebuild on for a front at R that moved by dR in the last step, or None
        (no band, or the front is still well inside it)."""
        band = model.band
        if band is None:
            return None
        new = band_for(model.scene, R)
        if band_moves(model.scene, band, R, dR) and new != band:
            return new
        return None

    def rebuild(self, old: Model, band: tuple[float, float], R: float) -> Model:
        """The model of ``old``'s scene rebuilt on ``band`` (front at R, for the log line).

        Raises:
            RuntimeError: The new mesh's bottom vertices differ from the old one's (the film
                state could not be carried over).
        """
        t0 = time.perf_counter()
        quasi = old.film.quasi_steady  # a quasi-steady study's closure holds its front
        closure = old.film.closure if quasi else None
        comm = old.problem.comm
        model = Model.from_scene(old.scene, comm, old.cache_dir, closure, quasi, band=band)
        r_new, r_old = model.film.line.r, old.film.line.r
        if r_new.shape != r_old.shape or np.max(np.abs(r_new - r_old)) > LINE_ROUND_OFF:
            raise RuntimeError(
                f"front band {band}: its mesh's bottom vertices differ from band {old.band}'s;"
                " the film state cannot be carried over"
            )
        self.rebuilds += 1
        self.rebuild_s += time.perf_counter() - t0
        self.slab_dofs.add(model.slab.num_dofs)
        if comm.rank == 0:
            _log.info("band moved to [%g, %g] (front R = %.4g)", *band, R)
        return model

    def checkpoint(self, model: Model) -> dict:
        """The front band (a resume rebuilds it) and its rebuild counters; {} without one."""
        if model.band is None:
            return {}
        return dict(
            band=np.array(model.band),
            band_rebuilds=self.rebuilds,
            band_rebuild_s=self.rebuild_s,
            band_slab_dofs=np.array(sorted(self.slab_dofs)),
        )

    @staticmethod
    def saved_band(model: Model, ck: dict) -> tuple[float, float] | None:
        """The checkpoint's band if the model has a band and it is another, else None."""
        if model.band is None or "band" not in ck:
            return None
        band = tuple(float(r) for r in ck["band"])
        return band if band != model.band else None

    def restore(self, model: Model, ck: dict) -> None:
        """The rebuild counters of a checkpoint (of a run with a band)."""
        if model.band is None or "band" not in ck:
            return
        self.rebuilds = int(ck["band_rebuilds"])
        self.rebuild_s = float(ck["band_rebuild_s"])
        self.slab_dofs = {int(n) for n in ck["band_slab_dofs"]}

    def summary(self, model: Model) -> dict:
        """``front_band``: the band's width, its last position, the rebuilds (how many, their
        wall time in s) and the smallest and largest slab; {} without a band."""
        if model.band is None:
            return {}
        band = dict(
            width=model.scene.numerics.front_band,
            final=list(model.band),
            rebuilds=self.rebuilds,
            rebuild_s=self.rebuild_s,
            slab_dofs_min=min(self.slab_dofs),
            slab_dofs_max=max(self.slab_dofs),
        )
        return dict(front_band=band)
