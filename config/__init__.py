"""Data only: the TOML files (defaults, maps, experiments) shipped as telehaptic.config."""
