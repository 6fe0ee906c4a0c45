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

# One formula, with the scene's other derived numbers (``femcell show`` prints it from there).
from ..config.derived import compressibility_number

__all__ = ["compressibility_number"]
