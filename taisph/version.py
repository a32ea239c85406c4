"""The package version (one place: taisph.__version__, run files' taisph_version)."""
__version__ = "0.1.0"
