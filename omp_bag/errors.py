"""The bag package's own exceptions."""

from omp_control.errors import OmpError


class BagError(OmpError):
    """A bag cannot be written or read (the reason names the file or topic)."""
