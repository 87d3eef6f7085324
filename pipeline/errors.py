"""The exception for a wrong command-line argument. In its own module so that the class is one and
the same however the CLI is started (`ppclmp …` or `python -m pipeline.cli …`, which loads
cli.py a second time as __main__)."""


class UsageError(ValueError):
    """A command-line argument is wrong (named in the message)."""
