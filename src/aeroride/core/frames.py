"""pandas for the ``to_dataframe()`` methods, imported when one is called.

pandas is the ``frame`` extra, not a dependency of the core: without it ``to_dataframe()``
raises a ``ModuleNotFoundError`` that says how to install it, not numpy's or pandas' own.
"""

from __future__ import annotations

from types import ModuleType

INSTALL = "pip install 'aeroride[frame]'"


def pandas() -> ModuleType:
    """The pandas module, or a ModuleNotFoundError naming the extra that brings it."""
    try:
        import pandas as pd
    except ModuleNotFoundError as e:
        if e.name != "pandas":
            raise
        raise ModuleNotFoundError(
            f"to_dataframe() needs pandas: {INSTALL}", name="pandas"
        ) from None
    return pd
