"""The cube frame: face order, the texel direction of every face and its inverse, texel solid angles.

Pure geometry (no resampling; that is :mod:`envlight.cubemap`).

Cube frame (OpenGL / KTX)
-------------------------
For texel ``(i, j)`` of an ``N x N`` face (``i`` = column, ``j`` = row, row 0 at the top),
``a = 2 (i + 1/2) / N - 1`` and ``b = 2 (j + 1/2) / N - 1``; the texel looks along

====  ==================  ====  ==================  ====  ==================
+X    ``( 1, -b, -a)``    +Y    ``( a,  1,  b)``    +Z    ``( a, -b,  1)``
-X    ``(-1, -b,  a)``    -Y    ``( a, -1, -b)``    -Z    ``(-a, -b, -1)``
====  ==================  ====  ==================  ====  ==================

A cube direction ``(x, y, z)`` is the envlight-v1 direction ``(x, y, -z)`` (see
:mod:`envlight.frame`), so the **+Z face shows the panorama centre**, +X its right quarter
(``u = 3W/4``) and +Y the zenith. Faces are always listed in :data:`FACES` order
(+X, -X, +Y, -Y, +Z, -Z).
"""

from __future__ import annotations

import numpy as np

from envlight.errors import check_choice

#: Face order used everywhere (names for files ``<stem>_<face>.exr``).
FACES = ("px", "nx", "py", "ny", "pz", "nz")
#: Human labels of :data:`FACES`.
FACE_LABELS = ("+X", "-X", "+Y", "-Y", "+Z", "-Z")
CUBE_FRAME = "opengl-ktx; cube(x,y,z)=envlight-v1(x,y,-z)"


def face_coordinates(size: int, offset: float = 0.5, count: int | None = None) -> np.ndarray:
    """Face coordinates ``2 (k + offset) / N - 1`` for ``k = 0 … count-1`` (default N)."""
    return 2.0 * (np.arange(size if count is None else count) + offset) / size - 1.0


def face_directions(face: str, size: int, *, offset: tuple[float, float] = (0.5, 0.5)) -> np.ndarray:
    """Cube-frame direction (not normalised) of every texel of one face, ``(N, N, 3)`` float64.

    The OpenGL/KTX face formulas of the module docstring with ``a = 2 (i + o_i) / N - 1``,
    ``b = 2 (j + o_j) / N - 1``; ``offset=(0.5, 0.5)`` is the texel centre, other offsets in
    [0, 1] give sub-texel positions. Components are in [-1, 1], the major axis is ±1.
    """
    check_choice("face", face, FACES)
    a, b = np.meshgrid(face_coordinates(size, offset[0]), face_coordinates(size, offset[1]))
    return cube_direction(face, a, b)


def cube_direction(face: str, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The face formula for face coordinates ``a``, ``b`` (same shape) → ``(..., 3)``."""
    one = np.ones_like(a)
    x, y, z = {
        "px": (one, -b, -a),
        "nx": (-one, -b, a),
        "py": (a, one, b),
        "ny": (a, -one, -b),
        "pz": (a, -b, one),
        "nz": (-a, -b, -one),
    }[face]
    return np.stack([x, y, z], axis=-1)


def cube_to_envlight(direction: np.ndarray) -> np.ndarray:
    """Cube-frame direction ``(..., 3)`` → envlight-v1 direction: ``(x, y, z) → (x, y, -z)``."""
    d = np.array(direction, dtype=np.float64, copy=True)
    d[..., 2] *= -1.0
    return d


def texel_solid_angles(size: int) -> np.ndarray:
    """Exact solid angle (sr, float64) of every texel of an ``N x N`` face, ``(N, N)``.

    The texel ``[x0, x1] x [y0, y1]`` of the face plane at distance 1 subtends
    ``F(x1, y1) - F(x0, y1) - F(x1, y0) + F(x0, y0)`` with
    ``F(x, y) = atan2(x y, sqrt(x^2 + y^2 + 1))`` (the solid angle of the rectangle from the
    face centre to ``(x, y)``; e.g. R. Driscoll, "Cubemap texel solid angle", 2012). The
    six faces sum to 4 pi; the same for every face.
    """
    edges = 2.0 * np.arange(size + 1) / size - 1.0
    x, y = np.meshgrid(edges, edges)
    f = np.arctan2(x * y, np.sqrt(x * x + y * y + 1.0))
    return f[1:, 1:] - f[:-1, 1:] - f[1:, :-1] + f[:-1, :-1]


def envlight_to_face_texel(direction: np.ndarray, size: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Envlight-v1 direction ``(..., 3)`` → (face index in :data:`FACES`, i, j) continuous texel
    coordinates (texel centres integer), inverting the OpenGL/KTX formulas: the face is
    the cube direction's major axis ``m``, then e.g. for +X ``a = -z/m``, ``b = -y/m`` and
    ``i = (a + 1) N / 2 - 1/2``. Ties go to the first face in order."""
    d = np.asarray(direction, dtype=np.float64)
    x, y, z = d[..., 0], d[..., 1], -d[..., 2]  # cube frame
    ax, ay, az = np.abs(x), np.abs(y), np.abs(z)
    face = np.where(
        (ax >= ay) & (ax >= az),
        np.where(x >= 0, 0, 1),
        np.where(ay >= az, np.where(y >= 0, 2, 3), np.where(z >= 0, 4, 5)),
    )
    a = np.empty_like(x)
    b = np.empty_like(x)
    with np.errstate(divide="ignore", invalid="ignore"):
        formulas = (
            (-z / x, -y / x),  # +X: (1, -b, -a) * x
            (-z / x, y / x),  # -X: (-1, -b, a) * (-x)
            (x / y, z / y),  # +Y: (a, 1, b) * y
            (-x / y, z / y),  # -Y: (a, -1, -b) * (-y)
            (x / z, -y / z),  # +Z: (a, -b, 1) * z
            (x / z, y / z),  # -Z: (-a, -b, -1) * (-z)
        )
        for index, (fa, fb) in enumerate(formulas):
            mask = face == index
            a[mask] = fa[mask]
            b[mask] = fb[mask]
    i = (np.nan_to_num(a) + 1.0) * size / 2.0 - 0.5
    j = (np.nan_to_num(b) + 1.0) * size / 2.0 - 0.5
    return face, i, j
