"""The project-wide base exception."""


class AeroRideError(Exception):
    """Base of aeroride's errors; the CLI prints these without a traceback."""
