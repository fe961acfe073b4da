"""The package version, in a module of its own so that every layer can read it without
importing the ``aogpu`` package's ``__init__`` (which imports every layer)."""

__version__ = "0.1.0"
