"""Plain, immutable, validated value objects: world, object, operator, experiment, region."""
from sbaes.model.constants import ANGLES, PARAMETERS, REGION_NAMES, SIZES
from sbaes.model.experiment import Clutter, Experiment, Release
from sbaes.model.operator import Literal, Operator
from sbaes.model.region import Box, Distance, Region, intersect_all
from sbaes.model.setup import Setup
from sbaes.model.world import (
                               Container,
                               Geometry,
                               Material,
                               ObjectSpec,
                               Physics,
                               Robot,
                               Surface,
                               World,
)

__all__ = ["ANGLES", "PARAMETERS", "REGION_NAMES", "SIZES", "Box", "Clutter", "Container",
           "Distance", "Experiment", "Geometry", "Literal", "Material", "ObjectSpec", "Operator",
           "Physics", "Region", "Release", "Robot", "Setup", "Surface", "World", "intersect_all"]
