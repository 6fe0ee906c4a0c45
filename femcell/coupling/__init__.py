"""The coupled slab-film problem: its unknowns, its SNES and the model a scene builds."""
