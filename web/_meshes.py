"""Unit meshes for the batched scene nodes: vertices (V, 3) float32 and faces (F, 3) uint32.

Each is centred on its local origin with unit size, so one instance is placed by a position,
an orientation and a per-axis scale.
"""

from __future__ import annotations

import numpy as np

__all__ = ["box", "cone", "cylinder", "prism", "sphere"]


def _mesh(vertices: list | np.ndarray, faces: list | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return np.asarray(vertices, np.float32), np.asarray(faces, np.uint32)


def box() -> tuple[np.ndarray, np.ndarray]:
    """The unit cube [-0.5, 0.5]^3, each face with its own vertices (flat normals)."""
    verts: list[list[float]] = []
    faces: list[list[int]] = []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            u, v = [a for a in range(3) if a != axis]
            base = len(verts)
            for du, dv in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                p = [0.0, 0.0, 0.0]
                p[axis], p[u], p[v] = 0.5 * sign, 0.5 * du, 0.5 * dv
                verts.append(p)
            # Counter-clockwise seen from outside: the (u, v) frame is right-handed with the
            # outward normal on the +x, -y and +z faces.
            right_handed = (axis == 1) != (sign > 0)
            if not right_handed:
                faces += [[base, base + 2, base + 1], [base, base + 3, base + 2]]
            else:
                faces += [[base, base + 1, base + 2], [base, base + 2, base + 3]]
    return _mesh(verts, faces)


def cylinder(segments: int = 24, axis: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """A cylinder of radius 0.5 and length 1 along ``axis`` (0 x, 1 y, 2 z), capped."""
    a = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    ring = np.stack([0.5 * np.cos(a), 0.5 * np.sin(a)], axis=1)
    # Local frame: the cylinder along local z, mapped to ``axis`` at the end.
    side_lo = np.column_stack([ring, np.full(segments, -0.5)])
    side_hi = np.column_stack([ring, np.full(segments, 0.5)])
    verts = [side_lo, side_hi, [[0, 0, -0.5]], [[0, 0, 0.5]], side_lo, side_hi]
    v = np.concatenate([np.asarray(x, float) for x in verts])
    n = segments
    lo_c, hi_c = 2 * n, 2 * n + 1
    cap_lo, cap_hi = 2 * n + 2, 3 * n + 2
    faces = []
    for i in range(n):
        j = (i + 1) % n
        faces += [[i, j, n + j], [i, n + j, n + i]]
        faces += [[lo_c, cap_lo + j, cap_lo + i], [hi_c, cap_hi + i, cap_hi + j]]
    v = _to_axis(v, axis)
    f = np.asarray(faces)
    if axis != 2:  # swapping two coordinates is a reflection: keep the faces outward
        f = f[:, ::-1]
    return _mesh(v, f)


def cone(segments: int = 16) -> tuple[np.ndarray, np.ndarray]:
    """A cone of base radius 0.5 and height 1 along local +x, base at x = 0, tip at x = 1
    (so an arrow head is placed at its base and scaled along x)."""
    a = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    ring = np.column_stack([np.zeros(segments), 0.5 * np.cos(a), 0.5 * np.sin(a)])
    v = np.concatenate([ring, [[1.0, 0.0, 0.0], [0.0, 0.0, 0.0]]])
    tip, centre = segments, segments + 1
    faces = []
    for i in range(segments):
        j = (i + 1) % segments
        faces += [[i, j, tip], [centre, j, i]]
    return _mesh(v, faces)


def sphere(subdivisions: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """An icosphere of radius 0.5."""
    t = (1.0 + 5.0**0.5) / 2.0
    v = [[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t], [0, -1, -t],
         [0, 1, -t], [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]]
    f = [[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4],
         [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8],
         [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]]
    verts = [np.asarray(p, float) / np.linalg.norm(p) for p in v]

    def mid(i: int, j: int, cache: dict[tuple[int, int], int]) -> int:
        key = (min(i, j), max(i, j))
        if key not in cache:
            m = verts[i] + verts[j]
            verts.append(m / np.linalg.norm(m))
            cache[key] = len(verts) - 1
        return cache[key]

    for _ in range(subdivisions):
        cache: dict[tuple[int, int], int] = {}
        nf = []
        for a, b, c in f:
            ab, bc, ca = mid(a, b, cache), mid(b, c, cache), mid(c, a, cache)
            nf += [[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]
        f = nf
    return _mesh(0.5 * np.asarray(verts), f)


def prism(outline: np.ndarray, height: float) -> tuple[np.ndarray, np.ndarray]:
    """A convex polygon ``outline`` (K, 2), counter-clockwise, extruded over
    ``[-height / 2, height / 2]`` in z, capped; each face with its own vertices."""
    xy = np.asarray(outline, float).reshape(-1, 2)
    k = len(xy)
    lo, hi = -height / 2, height / 2
    verts = [np.column_stack([xy, np.full(k, lo)]), np.column_stack([xy, np.full(k, hi)])]
    faces = []
    for i in range(1, k - 1):  # caps: fans (convex)
        faces += [[0, i + 1, i], [k, k + i, k + i + 1]]
    base = 2 * k
    side = []
    for i in range(k):
        j = (i + 1) % k
        quad = [[*xy[i], lo], [*xy[j], lo], [*xy[j], hi], [*xy[i], hi]]
        side.append(quad)
        b = base + 4 * i
        faces += [[b, b + 1, b + 2], [b, b + 2, b + 3]]
    v = np.concatenate([*verts, np.asarray(side, float).reshape(-1, 3)])
    return _mesh(v, faces)


def _to_axis(v: np.ndarray, axis: int) -> np.ndarray:
    """Map a mesh built along local z onto ``axis``."""
    if axis == 2:
        return v
    if axis == 1:
        return v[:, [0, 2, 1]]
    return v[:, [2, 1, 0]]
