"""vlmexplore: frontier-based exploration of unknown buildings with VLM guidance."""

__version__ = "0.1.0"
