"""The one array convention and the one direction frame of envlight.

Array convention
----------------
A panorama is an ``(H, W, 3) float32`` array of **linear** light (RGB, channels last, in
the input's units), equirectangular: rows are elevation (row 0 = zenith side), columns
are azimuth. Every function in envlight that takes or returns a panorama uses this layout;
LDR input is decoded from sRGB to linear by :mod:`envlight.io` before any light math.

Direction frame ``envlight-v1``
-------------------------------
Column ``u`` (pixel centre at ``u + 0.5``) and row ``v`` map to

* azimuth   ``phi   = (u + 0.5) / W * 2 pi - pi``  (image centre = 0, right = positive)
* elevation ``theta = pi / 2 - (v + 0.5) / H * pi``
* direction ``(sin phi cos theta, sin theta, -cos phi cos theta)``

so y is up, the frame is right-handed, the image centre looks along -Z and the image's right
quarter (u = 3W/4) along +X. A light's ``direction`` points from the viewer **toward** the
light. The pixel of row ``v`` covers the solid angle
``(2 pi / W) (pi / H) cos theta_v`` (exactly ``(2 pi / W)(sin theta_top - sin theta_bottom)``
is used, so the whole sphere sums to 4 pi).
"""

from __future__ import annotations

import math

import numpy as np

from envlight.errors import ParameterError

FRAME = "envlight-v1"

#: Rec. 709 / sRGB luminance weights of linear RGB (ITU-R BT.709-6, Y row of the RGB → XYZ
#: matrix): ``Y = 0.2126 R + 0.7152 G + 0.0722 B``. The one luma vector of envlight.
LUMA_REC709 = np.array([0.2126, 0.7152, 0.0722])


def as_radiance(pixels: np.ndarray, name: str = "pixels") -> np.ndarray:
    """``pixels`` in the array convention: ``(H, W, 3) float32`` (else :class:`ParameterError`
    naming ``name``), with non-finite and negative values set to 0 as the loader does (the
    array is copied only if it holds any)."""
    pixels = np.asarray(pixels, dtype=np.float32)
    if pixels.ndim != 3 or pixels.shape[2] != 3:
        raise ParameterError(f"{name} must have shape (H, W, 3); got {pixels.shape}")
    if not np.isfinite(pixels).all() or float(np.min(pixels, initial=0.0)) < 0.0:
        pixels = np.maximum(np.nan_to_num(pixels, nan=0.0, posinf=0.0, neginf=0.0), 0.0)
    return pixels


def area_size(height: int, width: int, columns: int) -> tuple[int, int]:
    """``(columns, rows)`` — OpenCV's size order — of an ``height × width`` image
    area-downsampled to ``columns`` (at least 1) with its aspect kept (rows rounded, ≥ 1)."""
    columns = max(int(columns), 1)
    return columns, max(1, int(round(height * columns / width)))


def area_downsample(array: np.ndarray, columns: int) -> np.ndarray:
    """``array`` ``(H, W)`` or ``(H, W, C)`` (float) area-averaged (``cv2.INTER_AREA``) to
    :func:`area_size`: each output pixel the mean of the input it covers, so a region's
    ``Σ L Ω`` (irradiance) and the mean are kept. The channel axis is kept (also C = 1)."""
    import cv2

    h, w = array.shape[:2]
    size = area_size(h, w, columns)
    small = cv2.resize(array, size, interpolation=cv2.INTER_AREA)
    return small.reshape(size[1], size[0], *array.shape[2:])


def pixel_to_azimuth_elevation(
    u: np.ndarray | float, v: np.ndarray | float, width: int, height: int
) -> tuple[np.ndarray, np.ndarray]:
    """Continuous pixel coordinates → (azimuth, elevation) in radians (envlight-v1).

    ``u`` in [-0.5, W - 0.5) maps to azimuth in [-pi, pi); ``v`` in [-0.5, H - 0.5] to
    elevation in [pi/2, -pi/2]. Integer coordinates are pixel centres.
    """
    u = np.asarray(u, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    azimuth = (u + 0.5) / width * (2.0 * np.pi) - np.pi
    elevation = np.pi / 2.0 - (v + 0.5) / height * np.pi
    return azimuth, elevation


def azimuth_elevation_to_direction(azimuth: np.ndarray | float, elevation: np.ndarray | float) -> np.ndarray:
    """(azimuth, elevation) in radians → unit direction ``(..., 3)`` (envlight-v1).

    ``d = (sin phi cos theta, sin theta, -cos phi cos theta)``; any real input, output on
    the unit sphere.
    """
    azimuth, elevation = np.broadcast_arrays(np.asarray(azimuth, dtype=np.float64), np.asarray(elevation, dtype=np.float64))
    cos_el = np.cos(elevation)
    return np.stack(
        [np.sin(azimuth) * cos_el, np.sin(elevation), -np.cos(azimuth) * cos_el], axis=-1
    )


def direction_to_azimuth_elevation(
    direction: np.ndarray, *, dtype: type = np.float64
) -> tuple[np.ndarray, np.ndarray]:
    """Direction ``(..., 3)`` (any non-zero length) → (azimuth, elevation) in radians.

    Inverse of :func:`azimuth_elevation_to_direction`: azimuth in (-pi, pi], elevation in
    [-pi/2, pi/2]. A zero vector gives (0, 0). ``dtype=np.float32`` computes in single
    precision (~1e-7 rad error; half the memory of a float64 map), e.g. for resampling maps.
    """
    d = np.asarray(direction, dtype=dtype)
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    azimuth = np.arctan2(x, -z)
    elevation = np.arctan2(y, np.hypot(x, z))
    return azimuth, elevation


def direction_to_pixel(
    direction: np.ndarray, width: int, height: int, *, dtype: type = np.float64
) -> tuple[np.ndarray, np.ndarray]:
    """Direction ``(..., 3)`` → continuous pixel coordinates (u, v), pixel centres integer.

    ``u = (phi + pi) / (2 pi) W - 0.5`` wrapped to [-0.5, W - 0.5);
    ``v = (pi/2 - theta) / pi H - 0.5``. ``dtype`` as in :func:`direction_to_azimuth_elevation`.
    """
    azimuth, elevation = direction_to_azimuth_elevation(direction, dtype=dtype)
    u = (azimuth + np.pi) / (2.0 * np.pi) * width - 0.5
    u = np.mod(u + 0.5, width) - 0.5
    v = (np.pi / 2.0 - elevation) / np.pi * height - 0.5
    return u, v


def pixel_to_direction(u: np.ndarray | float, v: np.ndarray | float, width: int, height: int) -> np.ndarray:
    """Continuous pixel coordinates → unit direction ``(..., 3)`` (envlight-v1)."""
    return azimuth_elevation_to_direction(*pixel_to_azimuth_elevation(u, v, width, height))


def row_elevations(height: int) -> np.ndarray:
    """Elevation (radians, float64) of each row's pixel centre, shape ``(H,)``."""
    return np.pi / 2.0 - (np.arange(height) + 0.5) / height * np.pi


def column_azimuths(width: int) -> np.ndarray:
    """Azimuth (radians, float64) of each column's pixel centre, shape ``(W,)``."""
    return (np.arange(width) + 0.5) / width * (2.0 * np.pi) - np.pi


def row_solid_angles(height: int, width: int) -> np.ndarray:
    """Solid angle (sr, float64) of one pixel in each row, shape ``(H,)``; sums to 4 pi.

    Exact cell area ``(2 pi / W) (sin theta_top - sin theta_bottom)`` of the equirect cell
    between elevations ``pi/2 - v pi/H`` and ``pi/2 - (v+1) pi/H``.
    """
    edges = np.pi / 2.0 - np.arange(height + 1) / height * np.pi
    return (2.0 * np.pi / width) * (np.sin(edges[:-1]) - np.sin(edges[1:]))


def cone_window(direction: np.ndarray, angle: float, height: int, width: int) -> tuple[np.ndarray, np.ndarray]:
    """Rows and columns of a ``height`` × ``width`` panorama that hold every pixel centre
    within ``angle`` radians of unit ``direction`` (a superset: ``np.ix_(rows, cols)`` of
    them covers the cone; all columns when the cone reaches a pole).

    Rows: elevation within ``angle`` (+ half a row) of the direction's. Columns: two
    directions whose horizontal parts are at least ``c = cos(reach)`` long and ``Δφ`` apart
    in azimuth are at least ``2·asin(c·sin(Δφ/2))`` apart (their chord is at least the chord
    of their horizontal parts), so ``|Δφ| ≤ 2·asin(sin(angle/2) / c)`` (+ one column), with
    ``reach`` the largest |elevation| of the rows.
    """
    d = np.asarray(direction, dtype=np.float64)
    elevations = row_elevations(height)
    elevation = float(np.arcsin(np.clip(d[1], -1.0, 1.0)))
    rows = np.nonzero(np.abs(elevations - elevation) <= angle + np.pi / height)[0]
    cols = np.arange(width)
    if rows.size:
        reach = float(np.max(np.abs(elevations[rows]))) + np.pi / height
        bound = math.sin(min(angle, np.pi) / 2.0) / math.cos(reach) if reach < np.pi / 2 else 2.0
        if bound < 1.0:
            span = 2.0 * math.asin(bound) + 2.0 * np.pi / width
            offset = (column_azimuths(width) - math.atan2(d[0], -d[2]) + np.pi) % (2.0 * np.pi) - np.pi
            cols = np.nonzero(np.abs(offset) <= span)[0]
    return rows, cols


def direction_grid(height: int, width: int, dtype: type = np.float32) -> np.ndarray:
    """Unit direction of every pixel centre, ``(H, W, 3)``. Costs 12·H·W bytes in float32."""
    cos_el = np.cos(row_elevations(height))[:, None]
    sin_el = np.sin(row_elevations(height))[:, None]
    az = column_azimuths(width)[None, :]
    grid = np.empty((height, width, 3), dtype=dtype)
    grid[..., 0] = np.sin(az) * cos_el
    grid[..., 1] = sin_el
    grid[..., 2] = -np.cos(az) * cos_el
    return grid


def cone_cosines(direction: np.ndarray, angle: float, height: int, width: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`cone_window` of unit ``direction`` and ``angle`` radians, and the cosine of the
    angle between ``direction`` and every pixel centre of that window, ``(len(rows),
    len(cols))`` float64, computed separably: ``cos θ_v (sin φ_u d_x − cos φ_u d_z) +
    sin θ_v d_y`` (the envlight-v1 pixel direction of :func:`pixel_to_direction`)."""
    d = np.asarray(direction, dtype=np.float64)
    rows, cols = cone_window(d, angle, height, width)
    elevation = row_elevations(height)[rows]
    azimuth = column_azimuths(width)[cols]
    horizontal = np.sin(azimuth) * d[0] - np.cos(azimuth) * d[2]
    return rows, cols, np.cos(elevation)[:, None] * horizontal[None, :] + (np.sin(elevation) * d[1])[:, None]


def nonzero_flat(array: np.ndarray) -> np.ndarray:
    """``np.flatnonzero`` of a 2-D array — the same indices in the same raster order — with
    only the rows holding a nonzero value scanned: a label map's lights cover few rows of an
    analysis image, and a full scan of every pixel each time would cost more than the work
    on those rows."""
    a = np.asarray(array)
    rows = np.flatnonzero(a.any(axis=1))
    if rows.size == 0:
        return np.zeros(0, dtype=np.intp)
    w = a.shape[1]
    if rows[-1] - rows[0] + 1 == rows.size:  # one band of rows: a view, no copy
        return np.flatnonzero(a[rows[0] : rows[-1] + 1]) + int(rows[0]) * w
    index = np.flatnonzero(a[rows])
    return rows[index // w] * w + index % w


def angular_distance_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle in degrees between directions ``a`` and ``b`` (``(..., 3)``, any length > 0).

    Uses ``atan2(|a x b|, a . b)``, accurate for small and near-antipodal angles (the cross
    product written out, cheaper than ``np.cross`` on two 3-vectors: docs/performance.md, with
    the command that measures it).
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    ax, ay, az = a[..., 0], a[..., 1], a[..., 2]
    bx, by, bz = b[..., 0], b[..., 1], b[..., 2]
    cross = np.sqrt((ay * bz - az * by) ** 2 + (az * bx - ax * bz) ** 2 + (ax * by - ay * bx) ** 2)
    return np.degrees(np.arctan2(cross, ax * bx + ay * by + az * bz))


def small_circle_centre(points: np.ndarray, weights: np.ndarray, *, min_points: int = 8) -> np.ndarray | None:
    """Centre of the small circle through unit vectors ``points`` ``(N, 3)``: the plane
    ``n · p = 1`` fitted by weighted least squares (a small circle of angular radius ``ρ``
    about ``c`` is the plane ``c · p = cos ρ``), ``c = n / |n|``: the centre on the side where
    the circle is smaller than a hemisphere (a circle of radius ρ > 90° about ``c`` is the one
    of radius 180° − ρ about ``−c``, which is returned). Returns None for fewer than
    ``min_points`` points or a degenerate fit (a great circle, ``|n|`` → ∞). Domain: unit
    vectors, weights ≥ 0; range: a unit vector or None."""
    if points.shape[0] < min_points:
        return None
    sw = np.sqrt(np.asarray(weights, dtype=np.float64))[:, None]
    normal, *_ = np.linalg.lstsq(points * sw, sw[:, 0], rcond=None)
    norm = float(np.linalg.norm(normal))
    if not np.isfinite(norm) or norm <= 1.0:  # |n| = 1 / |cos ρ| ≥ 1 for any small circle
        return None
    return normal / norm
