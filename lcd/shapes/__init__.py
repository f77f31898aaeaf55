"""Shapes: the geometry the simulator and the generic bank are both built of, and its way into pybullet.

- :mod:`lcd.shapes.meshes`: the one :class:`Mesh` type and every mesh builder (box,
  prism, merged, atlas, repeated, ellipsoid, tube).
- :mod:`lcd.shapes.textures`: the procedural textures (the workspaces' surfaces,
  the generic bank's balls and apple skins).
- :mod:`lcd.shapes.parts`: :class:`Part` (one rigid visual shape), :class:`Assembly`
  (an object's parts and textures), quaternion and colour helpers.
- :mod:`lcd.shapes.bodies`: a part as a pybullet visual shape or body, textures
  loaded by name (imports pybullet).

The object catalogues live with their users: the small objects and furniture in
:mod:`lcd.sim`, the generic categories in :mod:`lcd.priors`.
"""

from lcd.shapes.meshes import Mesh
from lcd.shapes.parts import Assembly, Part

__all__ = ["Assembly", "Mesh", "Part"]
