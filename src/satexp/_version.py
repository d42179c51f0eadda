"""The version of satexp: the one place it is written (below every layer; pyproject.toml and csrc/satexp.h repeat it)."""

__version__ = "0.2.0"
