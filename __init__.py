"""kinexplore: exploring unknown planar linkages with two robot arms."""

__version__ = "0.1.0"
from . import envs  # registers the environments
