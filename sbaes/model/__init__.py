"""Plain, immutable, validated value objects: world, object, operator, experiment."""
from sbaes.model.world import (Container, Geometry, Material, ObjectSpec, Physics, Robot,
                               Surface, World, SIZE_CATEGORIES)
from sbaes.model.operator import Literal, Operator
from sbaes.model.experiment import Clutter, Experiment, Release, PARAMETERS

__all__ = ["Container", "Geometry", "Material", "ObjectSpec", "Physics", "Robot", "Surface",
           "World", "SIZE_CATEGORIES", "Literal", "Operator", "Clutter", "Experiment", "Release",
           "PARAMETERS"]
