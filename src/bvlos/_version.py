"""The version of bvlos (also in pyproject.toml); a base module, so that any part may name it."""

__version__ = "0.1.0"
