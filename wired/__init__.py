"""wired: keeps the software wiring of a production cell right."""

__version__ = "0.1.0"
