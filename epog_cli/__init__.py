"""epog: exploration and sequential manipulation planning on 3-D scene graphs (EPoG) and its baselines."""

from importlib.metadata import PackageNotFoundError, version

try:  # the version is written once, in pyproject.toml; the installed distribution's metadata carries it
    __version__ = version("epog")
except PackageNotFoundError:  # a source tree that was never installed
    __version__ = "0+unknown"
