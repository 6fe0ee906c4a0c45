"""Discretisation: the gmsh slab mesh, the Taylor–Hood slab, the bottom line, the dolfinx
compatibility layer and exact reference solutions."""
