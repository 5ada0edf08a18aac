"""Maximum load-carrying capacity analysis of free-floating space manipulators."""

__version__ = '0.1.0'
