"""The physics core: plain functions and frozen dataclasses over floats and arrays in SI.

No file reading, no printing, no plotting, no unit strings (an import-linter contract in
pyproject.toml holds this).
"""
