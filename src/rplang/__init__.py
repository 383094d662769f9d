"""rplang: a robot language whose programs calibrate their own sensors while they run."""

__version__ = "0.1.0"
