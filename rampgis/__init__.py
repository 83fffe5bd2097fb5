"""rampgis: curb ramps from mobile-LiDAR point clouds, measured by form CEM-5773ADE.

The package is a chain of plain functions over plain data; see ``docs/design.md``.
Importing it has no side effects beyond installing a ``NullHandler`` on the package
logger.
"""

import logging

__version__ = "0.1.0"
__all__ = ["__version__"]

logging.getLogger(__name__).addHandler(logging.NullHandler())
