"""aeroride's command line."""
