"""The one exception type `model/` raises for bad input (an invalid gait is a result, not this)."""


class ModelInputError(ValueError):
    """An argument to the model is not usable: names the argument, what it was and what is expected."""
