"""The one exception type `fusion/` raises for bad input."""


class FusionError(ValueError):
    """A record cannot be used as asked (names the sensor/track and what was expected)."""
