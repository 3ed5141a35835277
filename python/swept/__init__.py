"""swept: neural implicit swept volumes for fast collision detection, from Python.

See help(swept._swept) for the conventions (units, signs, frames), the array rules and the
errors; every class and function carries its own docstring (help(swept.GccNn)).
"""
from . import _swept
from ._swept import *  # noqa: F401,F403  (the extension defines the whole API)

__doc__ = _swept.__doc__
__all__ = [name for name in dir(_swept) if not name.startswith("_")]
