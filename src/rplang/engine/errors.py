"""The engine's error, in a module of its own so that importing it costs no numpy (``rp check`` stays fast)."""


class CalibrationError(Exception):
    """The engine cannot do what was asked (update before getCorrection, no convergence, ...)."""
