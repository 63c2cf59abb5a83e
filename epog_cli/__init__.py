"""epog: exploration and sequential manipulation planning on 3-D scene graphs (EPoG) and its baselines."""

__version__ = "0.1.0"
