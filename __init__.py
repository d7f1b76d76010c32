"""kinexplore: exploring unknown planar linkages with two robot arms.

Importing the package registers the environments ``kinexplore/Scissors-v0``,
``kinexplore/Glasses-v0`` and ``kinexplore/Linkage-v0`` with Gymnasium (the moment Gymnasium is
imported, if it is not yet: importing kinexplore does not load Gymnasium or the physics).
"""

# pytest, run from a checkout, imports this file on its own (the checkout's root is this
# package): without a parent package there is nothing to register, and the tests import the
# installed kinexplore.
if __package__:
    from . import envs  # noqa: F401  (registers the environments)

__version__ = "0.1.0"
