"""Parameter sets shipped with fahvctl (TOML data files)."""
