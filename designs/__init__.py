"""Controller designs (installed as ``fahvctl.designs``) and their TOML design files."""
