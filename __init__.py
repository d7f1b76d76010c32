"""kinexplore: exploring unknown planar linkages with two robot arms.

Importing the package registers the environments ``kinexplore/Scissors-v0``,
``kinexplore/Glasses-v0`` and ``kinexplore/Linkage-v0`` with Gymnasium.
"""

from . import envs  # noqa: F401  (registers the environments)

__version__ = "0.1.0"
