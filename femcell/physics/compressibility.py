"""The compressibility number of a compressible-gas scene (paper section 3.3, Cuttle et al. 2022).

For a rigid cell fed from a large sealed gas volume, Cuttle et al. (2022) found that one number
predicts whether the flux diverges as the bubble reaches the rim (C > 1) or not (C <~ 1).
After the paper's non-dimensionalisation it is

    C = 4 Q0 V0 / (Rout^2 p_a) = 2 Q0 V0 / (V_cell p_a),

with ``V_cell = Rout^2 / 2`` the undeformed cell volume (pi -> 1/2). The second form is what
is computed, so that a planar cell (V_cell = Rout^2, flux per unit width) gets the same meaning:
the gas-volume change V0 p_b / p_a at the cell's typical viscous pressure p_b ~ Q0, over the
cell volume, times 2.

Pure Python, no numpy or dolfinx, so ``femcell show`` can call it instantly.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from femcell.config.scene import Scene

__all__ = ["compressibility_number"]


def compressibility_number(scene: Scene) -> float | None:
    """The compressibility number C = 4 Q0 V0 / (Rout^2 p_a) of a scene.

    Args:
        scene: A validated scene; V0 is the resolved one (:attr:`Scene.V0`: the cell volume for
            the syringe, the initial bubble volume for the bottle, unless given).

    Returns:
        C for the syringe and bottle laws; None for the incompressible laws and single phase
        (they are the limit p_a -> infinity, C = 0, but have no gas reservoir to speak of).
    """
    if not scene.compressible:
        return None
    inj = scene.injection
    return 2.0 * inj.Q0 * scene.V0 / (scene.cell_volume * inj.p_a)
