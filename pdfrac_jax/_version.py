"""The installed package's version (a source tree without metadata reads 0.0.0+unknown)."""

import importlib.metadata

try:
    __version__ = importlib.metadata.version("pdfrac_jax")
except importlib.metadata.PackageNotFoundError:  # running from a source tree
    __version__ = "0.0.0+unknown"
