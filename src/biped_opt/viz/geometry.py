"""Conversion of Pinocchio visual geometry into meshcat objects and into point sets.

Supported shapes (the coal / hpp-fcl classes Pinocchio builds from URDF ``<visual>`` tags):
Box, Sphere, Ellipsoid, Cylinder, Capsule, Cone, and meshes (``BVHModel*`` / ``Convex`` with a
``meshPath``; .stl, .dae and .obj are read by meshcat).  Other shapes (planes, half-spaces,
height fields) have no finite visual and are skipped.

Pinocchio's cylinders, capsules and cones have their axis along local z; meshcat's (three.js)
along local y, hence the intrinsic rotation of those shapes.
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass

import meshcat.geometry as mg
import numpy as np
import pinocchio as pin

__all__ = ["MeshcatPart", "geometry_points", "meshcat_material", "meshcat_parts", "rgba_of"]

# rotation taking three.js' y axis onto Pinocchio's z axis (rotation of +90 deg about x)
_Y_TO_Z = np.array(
    [[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, -1.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
)


@dataclass(frozen=True)
class MeshcatPart:
    """One meshcat object of a geometry: the shape and its fixed transform in the geometry frame."""

    geometry: mg.Geometry
    transform: np.ndarray  # (4, 4) homogeneous transform from the part to the geometry frame


def rgba_of(geom: pin.GeometryObject) -> np.ndarray:
    """Colour of a geometry object as RGBA in [0, 1] (Pinocchio's ``meshColor``)."""
    rgba = np.asarray(geom.meshColor, dtype=float).reshape(-1)
    if rgba.size != 4 or not np.all(np.isfinite(rgba)):
        return np.array([0.7, 0.7, 0.7, 1.0])
    return np.clip(rgba, 0.0, 1.0)


def meshcat_material(geom: pin.GeometryObject) -> mg.MeshPhongMaterial:
    """A Phong material with the geometry's colour and opacity."""
    r, g, b, a = rgba_of(geom)
    colour = (int(round(r * 255)) << 16) + (int(round(g * 255)) << 8) + int(round(b * 255))
    return mg.MeshPhongMaterial(color=colour, opacity=float(a))


def _translation(z: float) -> np.ndarray:
    m = np.eye(4)
    m[2, 3] = z
    return m


def _mesh_geometry(path: str) -> mg.Geometry | None:
    ext = os.path.splitext(path)[1].lower()
    readers = {".stl": mg.StlMeshGeometry, ".dae": mg.DaeMeshGeometry, ".obj": mg.ObjMeshGeometry}
    if ext not in readers or not os.path.isfile(path):
        return None
    return readers[ext].from_file(path)


def meshcat_parts(geom: pin.GeometryObject) -> list[MeshcatPart]:
    """Meshcat shapes of one Pinocchio geometry object (empty list if the shape is unsupported)."""
    shape = geom.geometry
    kind = type(shape).__name__
    if kind == "Box":
        return [MeshcatPart(mg.Box(list(2.0 * np.asarray(shape.halfSide))), np.eye(4))]
    if kind == "Sphere":
        return [MeshcatPart(mg.Sphere(float(shape.radius)), np.eye(4))]
    if kind == "Ellipsoid":
        return [MeshcatPart(mg.Ellipsoid(list(np.asarray(shape.radii))), np.eye(4))]
    if kind == "Cylinder":
        cyl = mg.Cylinder(2.0 * float(shape.halfLength), float(shape.radius))
        return [MeshcatPart(cyl, _Y_TO_Z)]
    if kind == "Cone":
        cone = mg.Cylinder(
            2.0 * float(shape.halfLength), radiusTop=0.0, radiusBottom=float(shape.radius)
        )
        return [MeshcatPart(cone, _Y_TO_Z)]
    if kind == "Capsule":
        h, r = float(shape.halfLength), float(shape.radius)
        return [
            MeshcatPart(mg.Cylinder(2.0 * h, r), _Y_TO_Z),
            MeshcatPart(mg.Sphere(r), _translation(h)),
            MeshcatPart(mg.Sphere(r), _translation(-h)),
        ]
    mesh_path = getattr(geom, "meshPath", "")
    if mesh_path and mesh_path.upper() not in ("BOX", "SPHERE", "CYLINDER", "CAPSULE", "CONE"):
        mesh = _mesh_geometry(mesh_path)
        if mesh is not None:
            scale = np.diag(np.append(np.asarray(geom.meshScale, dtype=float), 1.0))
            return [MeshcatPart(mesh, scale)]
    warnings.warn(
        f"visual geometry {geom.name!r} of type {kind} (mesh {mesh_path!r}) cannot be shown; "
        "supported: Box, Sphere, Ellipsoid, Cylinder, Capsule, Cone and .stl/.dae/.obj meshes",
        stacklevel=2,
    )
    return []


def _circle(radius: float, z: float, n: int = 24) -> np.ndarray:
    a = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    return np.column_stack([radius * np.cos(a), radius * np.sin(a), np.full(n, z)])


def _sphere_points(radii: np.ndarray, n: int = 12) -> np.ndarray:
    th = np.linspace(0.0, np.pi, n)
    ph = np.linspace(0.0, 2.0 * np.pi, 2 * n, endpoint=False)
    tt, pp = np.meshgrid(th, ph)
    unit = np.column_stack(
        [(np.sin(tt) * np.cos(pp)).ravel(), (np.sin(tt) * np.sin(pp)).ravel(), np.cos(tt).ravel()]
    )
    return unit * np.asarray(radii, dtype=float)


def geometry_points(geom: pin.GeometryObject) -> np.ndarray | None:
    """Points on the surface of a geometry, in its own frame [m], shape (P, 3).

    The convex hull of their projection is the outline of the shape in any projection plane
    (exact for boxes, cylinders' end circles and mesh vertices; 12 x 24 samples for spheres).
    Returns None for unsupported shapes.
    """
    shape = geom.geometry
    kind = type(shape).__name__
    if kind == "Box":
        h = np.asarray(shape.halfSide, dtype=float)
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        return signs * h
    if kind == "Sphere":
        return _sphere_points(np.full(3, float(shape.radius)))
    if kind == "Ellipsoid":
        return _sphere_points(np.asarray(shape.radii))
    if kind in ("Cylinder", "Cone"):
        h, r = float(shape.halfLength), float(shape.radius)
        top = _circle(r, h) if kind == "Cylinder" else np.array([[0.0, 0.0, h]])
        return np.vstack([top, _circle(r, -h)])
    if kind == "Capsule":
        h, r = float(shape.halfLength), float(shape.radius)
        s = _sphere_points(np.full(3, r))
        return np.vstack([s + [0.0, 0.0, h], s - [0.0, 0.0, h]])
    vertices = getattr(shape, "vertices", None)
    if callable(vertices):
        pts = np.asarray(vertices(), dtype=float)
        if pts.ndim == 2 and pts.shape[1] == 3 and pts.shape[0] > 0:
            return pts
    return None
