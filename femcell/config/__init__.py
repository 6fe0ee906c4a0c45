"""Configuration: scenes (validated, TOML) and SI units."""
