"""Configuration: the scene, validated, read from and written to TOML, and its SI inputs.

Modules, each importing only those listed before it: ``validation`` (the engine: field
specifications, :class:`~femcell.config.validation.SceneError`), ``units`` (the SI
``[physical]`` table and its conversion), ``schema`` (the sections and every key's range,
default and meaning; ``describe_keys``), ``scene`` (the :class:`~femcell.config.scene.Scene`),
``toml_io`` (TOML files, bundled scenes, overrides) and ``derived`` (what ``femcell show``
adds).
"""
