"""MJCF models of hexfail_mj (installed as the package hexfail_mj.models)."""
