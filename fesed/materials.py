"""Named materials of the seed paper.

Fluids: seed Table 3 (density kg/m^3, dynamic viscosity Pa s).
Particles: seed Table 2 (diameter m, density kg/m^3).
"""

from types import MappingProxyType

#: name -> (density [kg/m^3], dynamic viscosity [Pa s]); seed Table 3.
FLUIDS = MappingProxyType({
    "air": (1.1839, 1.86e-5),
    "water": (1000.0, 8.9e-4),
    "water-glycerol": (1150.0, 8.9e-3),
})

#: Seed Table 2: particle diameter [m] and density [kg/m^3].
PARTICLE_DIAMETER = 1.0e-4
PARTICLE_DENSITY = 2500.0

#: Seed Table 2: column width (x and y) and height (z) [m].
COLUMN_SIZE = (4.0e-3, 4.0e-3, 6.0e-3)

#: Standard gravity [m/s^2]; acts along -z.
STANDARD_GRAVITY = 9.81
