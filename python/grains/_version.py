"""The package's version, in one place (the modules below the package's facade read it here)."""

__version__ = "0.1.0"
