"""aeroride: ride and aero-platform analysis of high-downforce race cars."""

__version__ = "0.1.0"
