"""Swept surface of a cylindrical cutter under subdivided motions (dissertation ch. 4 and 5).

``motion``     the subdivided one-parameter motion and the screw line attached to each position (Eq. 4.7)
``planes``     planes, points and velocities moved by homogeneous dual quaternions (Eqs. 2.14-2.15, 4.9-4.16)
``cylinder``   characteristic curves, face rulings and edge grazing points per position (Eqs. 2.38-2.43)
``tensor``     the tensor-product scheme (Eq. 5.2) and the swept surface of two-parameter motions (ch. 5)
``check``      the independent envelope check N . V = 0 (Eq. 4.1) on a dense sampling of the cutter
``mesh``       triangle meshes and PLY / STL / OBJ / CSV writers, labelled by contributing feature
``poses``      key poses given directly (Table 4.1, CSV)
"""

from .cylinder import cylinder_keys, sweep_cylinder
from .model import FEATURES, Cylinder, SweptSurface
from .motion import DiscreteMotion, subdivide_motion

__all__ = ["FEATURES", "Cylinder", "SweptSurface", "cylinder_keys", "sweep_cylinder", "DiscreteMotion",
           "subdivide_motion"]
