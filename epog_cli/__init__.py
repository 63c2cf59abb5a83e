"""epog: exploration and sequential manipulation planning on 3-D scene graphs (EPoG) and its baselines."""


def __getattr__(name: str) -> str:
    """Return ``__version__``: written once, in pyproject.toml, and read from the installed
    distribution's metadata when first asked (``epog --help`` stays free of importlib.metadata)."""
    if name != "__version__":
        raise AttributeError(f"module 'epog_cli' has no attribute {name!r}")
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("epog")
    except PackageNotFoundError:  # a source tree that was never installed
        return "0+unknown"
