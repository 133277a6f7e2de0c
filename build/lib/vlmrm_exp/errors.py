"""Errors every stage may raise; nothing here imports the rest of the package."""


class ConfigError(ValueError):
    """A config mistake, reported as one line (exit 2) before any heavy work."""
