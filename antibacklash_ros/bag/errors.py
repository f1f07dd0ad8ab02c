"""The one error type of the bag tools: a bag that cannot be used, said in one line."""

from __future__ import annotations


class BagError(Exception):
    """A bag is missing, unreadable, corrupt or does not hold what is needed.

    The message is one line that names the bag and what is wrong with it; the
    command line prints it and exits with status 2.
    """
