"""Analysis checks (installed as ``fahvctl.analysis``): gain selection, exponents, trims."""
