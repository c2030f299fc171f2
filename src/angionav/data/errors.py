"""Errors a user sees when a dataset is missing or malformed: one line that names the path."""

from angionav.errors import AngionavError


class DatasetError(AngionavError, RuntimeError):
    """A dataset folder or file is missing or unreadable."""
