"""Triangle meshes with named face groups, and the measures used to test them.

A :class:`Mesh` holds ``vertices`` (V, 3) [m], ``faces`` (F, 3) vertex indices and
``groups`` mapping a name (``"outlet_lid"``, ``"wall_band_2"``, ``"panel_x0_lower"``)
to the face indices that belong to it.  Faces are wound so that the right-hand
normal ``(v1 - v0) x (v2 - v0)`` points *into* the granular domain.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Mesh:
    vertices: np.ndarray
    faces: np.ndarray
    groups: dict = field(default_factory=dict)

    def __post_init__(self):
        v = np.asarray(self.vertices, dtype=float).reshape(-1, 3)
        f = np.asarray(self.faces, dtype=int).reshape(-1, 3)
        if f.size and (f.min() < 0 or f.max() >= len(v)):
            raise ValueError("faces: vertex index out of range")
        object.__setattr__(self, "vertices", v)
        object.__setattr__(self, "faces", f)
        object.__setattr__(self, "groups", {k: np.asarray(g, dtype=int) for k, g in self.groups.items()})

    # ---- construction ---------------------------------------------------------
    @staticmethod
    def empty() -> "Mesh":
        return Mesh(np.zeros((0, 3)), np.zeros((0, 3), dtype=int), {})

    def __add__(self, other: "Mesh") -> "Mesh":
        off_v, off_f = len(self.vertices), len(self.faces)
        groups = {k: g.copy() for k, g in self.groups.items()}
        for k, g in other.groups.items():
            groups[k] = np.concatenate([groups.get(k, np.zeros(0, int)), g + off_f])
        return Mesh(np.vstack([self.vertices, other.vertices]),
                    np.vstack([self.faces, other.faces + off_v]), groups)

    def with_group(self, name: str) -> "Mesh":
        """The same mesh with all its faces in one (additional) group ``name``."""
        groups = dict(self.groups)
        groups[name] = np.arange(len(self.faces))
        return Mesh(self.vertices, self.faces, groups)

    def flipped(self) -> "Mesh":
        return Mesh(self.vertices, self.faces[:, ::-1], self.groups)

    def subset(self, names) -> "Mesh":
        """Mesh made of the faces of the named groups (group structure kept)."""
        keep = np.zeros(len(self.faces), bool)
        keep[np.concatenate([self.groups[n] for n in names])] = True
        part = self.faces_where(keep)
        return Mesh(part.vertices, part.faces, {k: g for k, g in part.groups.items() if len(g)})

    def faces_where(self, keep) -> "Mesh":
        """Mesh made of the faces where the boolean mask ``keep`` (F,) is true (groups
        renumbered, empty groups kept empty)."""
        keep = np.asarray(keep, bool).reshape(-1)
        if len(keep) != len(self.faces):
            raise ValueError(f"keep: {len(keep)} entries for {len(self.faces)} faces")
        remap = -np.ones(len(self.faces), int)
        remap[keep] = np.arange(int(keep.sum()))
        groups = {k: remap[g[keep[g]]] for k, g in self.groups.items()}
        return Mesh(self.vertices, self.faces[keep], groups)

    # ---- measures ----------------------------------------------------------------
    def triangles(self) -> np.ndarray:
        """(F, 3, 3) array of the triangles' corner coordinates [m]."""
        return self.vertices[self.faces]

    def normals(self) -> np.ndarray:
        """Unit normals (F, 3), pointing into the granular domain by construction."""
        t = self.triangles()
        n = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
        return n / np.linalg.norm(n, axis=1, keepdims=True)

    def face_areas(self) -> np.ndarray:
        """Area of each face [m^2]."""
        t = self.triangles()
        return 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)

    def area(self, group: str | None = None) -> float:
        """Total area [m^2] of the mesh or of one group."""
        a = self.face_areas()
        return float(a.sum() if group is None else a[self.groups[group]].sum())

    def centroids(self) -> np.ndarray:
        return self.triangles().mean(axis=1)

    def enclosed_volume(self) -> float:
        """Volume [m^3] enclosed by a closed mesh with inward normals.

        Divergence theorem: V = -(1/3) sum_f (c_f . n_f) A_f (minus because the
        normals point inwards).
        """
        return float(-np.sum(np.einsum("ij,ij->i", self.centroids(), self.normals())
                             * self.face_areas()) / 3.0)

    def bounding_box(self) -> tuple[np.ndarray, np.ndarray]:
        return self.vertices.min(axis=0), self.vertices.max(axis=0)


def quad(p0, p1, p2, p3, group: str) -> Mesh:
    """Planar quadrilateral p0-p1-p2-p3 (counter-clockwise seen from the inner side)."""
    v = np.array([p0, p1, p2, p3], dtype=float)
    return Mesh(v, [[0, 1, 2], [0, 2, 3]], {group: [0, 1]})


def polygon_ring(outer, inner, group: str) -> Mesh:
    """Planar band between two closed polylines with the same number of points.

    Both polylines run in the same sense; the band is wound so that its normal is
    that of the outer polyline's sense (right-hand rule).
    """
    outer = np.asarray(outer, float)
    inner = np.asarray(inner, float)
    if outer.shape != inner.shape:
        raise ValueError("polygon_ring: outer and inner need the same number of points")
    n = len(outer)
    v = np.vstack([outer, inner])
    faces = []
    for i in range(n):
        j = (i + 1) % n
        faces += [[i, j, n + j], [i, n + j, n + i]]
    return Mesh(v, faces, {group: np.arange(len(faces))})


def extrude_profile_y(profile_xz, y0: float, y1: float, groups) -> Mesh:
    """Walls of a prism: a polyline in the x–z plane extruded from y = y0 to y1.

    ``profile_xz`` is a list of (x, z) points; segment i gets the group name
    ``groups[i]``.  The polyline must run so that the domain is on its left when
    looking along -y (i.e. counter-clockwise in the x–z plane seen from +y ... see
    tests for the orientation check).
    """
    m = Mesh.empty()
    pts = np.asarray(profile_xz, float)
    for i in range(len(pts) - 1):
        (xa, za), (xb, zb) = pts[i], pts[i + 1]
        m = m + quad((xa, y0, za), (xb, y0, zb), (xb, y1, zb), (xa, y1, za), groups[i])
    return m
