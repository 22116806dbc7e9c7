"""Errors that a CLI turns into one clear line, defined apart from the torch modules that raise them so
that the CLI can name them before it imports torch."""


class DatasetError(ValueError):
    """A dataset that is missing, malformed, or does not match what was asked."""


class RankLostError(RuntimeError):
    """Another rank stopped (crashed, killed, or lost its machine) while this one waited for it."""
