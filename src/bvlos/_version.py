"""The version of bvlos, read from the installed package's metadata (``version`` in pyproject.toml is the one
source); a base module, so that any part may name it without importing the package face."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("bvlos")
except PackageNotFoundError:  # a source tree on the path that was never installed
    __version__ = "0+unknown"
