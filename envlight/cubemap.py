"""Equirectangular panorama ↔ cube map, with an antialiasing (area) filter.

The cube frame (face order, the OpenGL/KTX texel directions, +Z = panorama centre) is
:mod:`envlight.cubeface`; this module resamples into it and back.

Layouts (:data:`LAYOUTS`): ``hcross`` 4N x 3N with +Y at cell (col 1, row 0), row 1 = -X,
+Z, +X, -Z, -Y at (1, 2); ``vcross`` 3N x 4N with the same top three rows and -Z at (1, 3)
rotated 180° (Filament / cmft / CubeMapGen; ``vcross_style="unrotated"`` for the Unity /
DirectXTex style); ``strip`` 6N x N in face order; ``faces`` six separate images. Empty
cells are 0.

Filters (:data:`METHODS`): ``nearest`` and ``bilinear`` sample the panorama at each texel
centre; ``area`` averages it over each texel's footprint, so small faces and the polar
faces do not alias. All resampling is ``cv2.remap`` with per-face maps computed once per
(panorama size, face size) and cached.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from types import ModuleType

import numpy as np

from envlight import frame
from envlight.cubeface import (
    CUBE_FRAME,
    FACE_LABELS,
    FACES,
    cube_direction,
    cube_to_envlight,
    envlight_to_face_texel,
    face_coordinates,
    texel_solid_angles,
)
from envlight.errors import ImageShapeError, ParameterError, check_choice
from envlight.heap import release_freed_memory
from envlight.limits import MAX_EQUIRECT_WIDTH, MAX_FACE_SIZE

LAYOUTS = ("hcross", "vcross", "faces", "strip")
VCROSS_STYLES = ("rotated", "unrotated")
#: (column, row) cell of each face, in face-size units.
HCROSS_CELLS = {"py": (1, 0), "nx": (0, 1), "pz": (1, 1), "px": (2, 1), "nz": (3, 1), "ny": (1, 2)}
VCROSS_CELLS = {"py": (1, 0), "nx": (0, 1), "pz": (1, 1), "px": (2, 1), "ny": (1, 2), "nz": (1, 3)}
#: Layout grid size (columns, rows) in faces.
LAYOUT_GRID = {"hcross": (4, 3), "vcross": (3, 4), "strip": (6, 1)}
HALF_MAX = 65504.0


# --------------------------------------------------------------------------- parameters


#: ``envlight cubemap --quality`` presets (``filter`` and EXR sample ``dtype``): fast point-samples
#: (bilinear: more texel error than the area filter, and faster), balanced is
#: the default (area, half), best stores float32 samples (no half-float rounding; 3× the file).
#: Figures: docs/accuracy.md; explicit ``--filter``/``--dtype`` override a preset.
QUALITY_PRESETS: dict[str, dict[str, str]] = {
    "fast": {"filter": "bilinear", "dtype": "half"},
    "balanced": {"filter": "area", "dtype": "half"},
    "best": {"filter": "area", "dtype": "float"},
}


@dataclass(frozen=True)
class CubemapParams:
    """How to build a cube map.

    ``face_size`` N (texels per edge, at most :data:`envlight.limits.MAX_FACE_SIZE`;
    ``None`` = panorama width / 4 capped at that bound, where one texel at a
    face centre spans about one panorama pixel); ``filter`` one of :data:`METHODS`;
    ``layout`` one of :data:`LAYOUTS` and ``vcross_style`` one of :data:`VCROSS_STYLES`
    (used when the faces are assembled).
    """

    face_size: int | None = None
    filter: str = "area"
    layout: str = "hcross"
    vcross_style: str = "rotated"

    def __post_init__(self) -> None:
        check_choice("filter", self.filter, METHODS)
        check_choice("layout", self.layout, LAYOUTS)
        check_choice("vcross_style", self.vcross_style, VCROSS_STYLES)
        if self.face_size is not None and (not isinstance(self.face_size, int) or not 1 <= self.face_size <= MAX_FACE_SIZE):
            raise ParameterError(f"face_size={self.face_size!r} must be an integer in [1, {MAX_FACE_SIZE}] (or None for width/4)")

    def resolved_face_size(self, width: int) -> int:
        """The face size for a panorama ``width`` pixels wide."""
        return self.face_size if self.face_size is not None else min(max(1, width // 4), MAX_FACE_SIZE)


@dataclass(frozen=True)
class CubemapResult:
    """Six ``(N, N, 3) float32`` faces in :data:`FACES` order and how they were made."""

    faces: tuple[np.ndarray, ...]
    params: CubemapParams
    face_size: int
    source_size: tuple[int, int]  # panorama (width, height)

    def face(self, name: str) -> np.ndarray:
        """One face by name (``'px'`` … ``'nz'``)."""
        return self.faces[FACES.index(check_choice("face", name, FACES))]

    def attributes(self) -> dict[str, str]:
        """EXR header string attributes recording layout, face order, frame and filter."""
        return layout_attributes(self.params.layout, self.params.vcross_style, self.params.filter, self.face_size)


def layout_attributes(layout: str, vcross_style: str, filter: str, face_size: int) -> dict[str, str]:
    """The ``envlight:*`` header attributes of a cube map image."""
    attributes = {
        "envlight:layout": layout,
        "envlight:face_order": ",".join(FACE_LABELS),
        "envlight:frame": CUBE_FRAME,
        "envlight:filter": filter,
        "envlight:face_size": str(face_size),
    }
    if layout == "vcross":
        attributes["envlight:vcross_style"] = vcross_style
    return attributes


# --------------------------------------------------------------------------- maps

#: Samples of the 1D elevation tables (side faces: b / sqrt(1 + a^2); polar: sqrt(a^2 + b^2)).
#: Linear interpolation error < 1e-6 px at 8K (v'' <= 0.65 H / pi, spacing 2/32000).
_TABLE_SAMPLES = 32001


def _lookup(x: np.ndarray, table_x: np.ndarray, table_y: np.ndarray) -> np.ndarray:
    """Linear interpolation in a uniform 1D table (``np.interp`` semantics, clamped ends),
    done by ``cv2.remap`` on the ``1 x T`` table (exact float weights, multithreaded)."""
    cv2 = _cv2()
    step = (table_x[-1] - table_x[0]) / (table_x.size - 1)
    index = ((np.asarray(x, dtype=np.float32) - np.float32(table_x[0])) / np.float32(step)).astype(np.float32)
    np.clip(index, 0.0, table_x.size - 1.0, out=index)
    image = np.asarray(table_y, dtype=np.float32)[None, :]
    rows = np.zeros_like(index)
    return cv2.remap(image, index, rows, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)


def _elevation_rows(t: np.ndarray, kind: str, width: int, height: int) -> np.ndarray:
    """Panorama row ``v`` (frame.direction_to_pixel) of the +Z face column ``a = 0`` at
    ``b = t`` (``kind='side'``) or of the +Y face at ``a = t, b = 0`` (``'polar'``)."""
    zeros = np.zeros_like(t)
    if kind == "side":
        cube = np.stack([zeros, -t, np.ones_like(t)], axis=-1)
    else:
        cube = np.stack([t, np.ones_like(t), zeros], axis=-1)
    return frame.direction_to_pixel(cube_to_envlight(cube), width, height)[1]


def _mirror_columns(right: np.ndarray, size: int, flip: float | None = None, columns: int | None = None) -> np.ndarray:
    """Full ``(rows, size) float32`` array from its right half (columns ``size//2 …``),
    the left half being the mirror image (``flip - value`` if ``flip`` is given); with
    ``columns`` > size, allocated that wide with the last column repeated (one buffer, no
    padding copy)."""
    half = size // 2
    out = np.empty((right.shape[0], columns or size), dtype=np.float32)
    out[:, half:size] = right
    mirror = right[:, ::-1] if size % 2 == 0 else right[:, :0:-1]
    out[:, :half] = mirror if flip is None else flip - mirror
    out[:, size:] = out[:, size - 1 : size]
    return out


def _symmetric(t: np.ndarray) -> bool:
    return bool(np.allclose(t[::-1], -t, atol=1e-12, rtol=0.0))


def grid_maps(ta: np.ndarray, tb: np.ndarray, width: int, height: int, columns: int | None = None) -> tuple[tuple[np.ndarray, np.ndarray], ...]:
    """Panorama pixel coordinates ``(u, v)`` of the face points ``a = ta[i]``, ``b = tb[j]``.

    Returns six ``(map_u, map_v)`` pairs of ``(len(tb), columns) float32`` in :data:`FACES`
    order, as :func:`envlight.frame.direction_to_pixel` gives them for the face formulas of
    :mod:`envlight.cubeface` (u in [-0.5, W - 0.5), wrapped; v clamped to [0, H - 1] so the
    poles never wrap).
    ``ta`` and ``tb`` must be symmetric about 0 (as texel centres and corners are).
    ``columns`` (≥ ``len(ta)``, default ``len(ta)``): the maps' width, the extra columns
    repeating the last point. The four side faces share one v map (read-only).

    The cube's structure saves work without a second convention: on the four side faces
    u depends only on ``a`` and v only on ``b / sqrt(1 + a^2)`` (the tangent of the
    elevation); on the polar faces v depends only on ``sqrt(a^2 + b^2)``. Those come from
    ``direction_to_pixel`` on one row or on fine 1D tables (linear interpolation); only the
    polar faces' azimuth needs the full grid (float32, right half, mirrored:
    ``a -> -a`` maps u to ``W - 1 - u``); -Y is +Y upside down with ``v -> H - 1 - v``.
    """
    ta = np.asarray(ta, dtype=np.float64)
    tb = np.asarray(tb, dtype=np.float64)
    if not (_symmetric(ta) and _symmetric(tb)):
        raise ParameterError("grid_maps needs face coordinates symmetric about 0")
    half = ta.size // 2
    right = ta[half:]  # a >= 0; the left half is its mirror image (column k <-> size-1-k)
    table_t = np.linspace(-1.0, 1.0, _TABLE_SAMPLES)
    ratio = (tb[:, None] / np.sqrt(1.0 + right[None, :] ** 2)).astype(np.float32)
    columns = columns or ta.size
    v_side = _mirror_columns(_lookup(ratio, table_t, _elevation_rows(table_t, "side", width, height)), ta.size, columns=columns)
    np.clip(v_side, 0.0, height - 1.0, out=v_side)
    table_r = np.linspace(0.0, math.sqrt(2.0) + 1e-9, _TABLE_SAMPLES)
    rho = np.hypot(right[None, :], tb[:, None]).astype(np.float32)
    v_top = _mirror_columns(_lookup(rho, table_r, _elevation_rows(table_r, "polar", width, height)), ta.size, columns=columns)
    np.clip(v_top, 0.0, height - 1.0, out=v_top)
    # +Y azimuth on the right half, mirrored onto the left half (a -> -a: u -> W - 1 - u).
    a, b = np.meshgrid(right.astype(np.float32), tb.astype(np.float32))
    top = np.stack([a, np.ones_like(a), -b], axis=-1)  # envlight of cube +Y (a, 1, b)
    u_right = frame.direction_to_pixel(top, width, height, dtype=np.float32)[0]
    u_top = _mirror_columns(u_right, ta.size, flip=width - 1.0, columns=columns)
    # -Y's u is +Y's upside down (a view); each side face's u is one row repeated (a
    # broadcast view): cv2.remap accepts both, and the six faces' maps then hold 4 N² floats
    # instead of 9
    maps: dict[str, tuple[np.ndarray, np.ndarray]] = {
        "py": (u_top, v_top),
        "ny": (u_top[::-1], np.ascontiguousarray((height - 1.0) - v_top[::-1])),
    }
    for name in ("px", "nx", "pz", "nz"):
        row = cube_to_envlight(cube_direction(name, ta, np.full_like(ta, tb[0])))
        u_row = np.empty(columns, dtype=np.float32)
        u_row[: ta.size] = frame.direction_to_pixel(row, width, height)[0]
        u_row[ta.size :] = u_row[ta.size - 1]
        maps[name] = (np.broadcast_to(u_row, (tb.size, columns)), v_side)
    return tuple(maps[name] for name in FACES)



@functools.lru_cache(maxsize=8)
def face_maps(size: int, width: int, height: int) -> tuple[tuple[np.ndarray, np.ndarray], ...]:
    """``(map_u, map_v)`` float32 ``(N, N)`` of every texel centre, per face (:func:`grid_maps`).

    Cached: treat the arrays as read-only.
    """
    centres = face_coordinates(size)
    return grid_maps(centres, centres, width, height)


#: Corner-map widths are padded to a multiple of this: ``cv2.remap`` (OpenCV 5.1) was once
#: measured slower with odd map widths; re-measured, not consistently (docs/performance.md).
_MAP_COLUMN_MULTIPLE = 16


@functools.lru_cache(maxsize=8)
def corner_maps(size: int, width: int, height: int) -> tuple[tuple[np.ndarray, np.ndarray], ...]:
    """``(map_u, map_v)`` float32 of every texel corner, per face: ``(N+1, P)`` with the
    ``N+1`` corners first and the columns padded (last corner repeated) to a multiple of
    :data:`_MAP_COLUMN_MULTIPLE` (see there). Cached."""
    corners = face_coordinates(size, 0.0, size + 1)
    padded = -(-(size + 1) // _MAP_COLUMN_MULTIPLE) * _MAP_COLUMN_MULTIPLE
    return grid_maps(corners, corners, width, height, columns=padded)


# --------------------------------------------------------------------------- resampling


def _cv2() -> ModuleType:
    """OpenCV, imported at first use: the CLI imports this module for :class:`CubemapParams`
    while it parses options, before :mod:`envlight.io` has set ``OPENCV_IO_ENABLE_OPENEXR``
    (read when cv2 is imported), and cv2 costs about as much again as numpy to import."""
    import cv2

    return cv2


def _remap_all(pixels: np.ndarray, size: int, interpolation: int, *, corners: bool = False) -> list[np.ndarray]:
    """``cv2.remap`` (float maps: exact float weights in OpenCV >= 5) onto every face."""
    cv2 = _cv2()
    height, width = pixels.shape[:2]
    maps = (corner_maps if corners else face_maps)(size, width, height)
    return [cv2.remap(pixels, u, v, interpolation, borderMode=cv2.BORDER_WRAP) for u, v in maps]


def _faces_nearest(pixels: np.ndarray, size: int) -> list[np.ndarray]:
    """Nearest-pixel sampling at each texel centre: ``F(i, j) = P[round(v), round(u)]``."""
    return _remap_all(pixels, size, _cv2().INTER_NEAREST)


def _faces_bilinear(pixels: np.ndarray, size: int) -> list[np.ndarray]:
    """Bilinear sampling at each texel centre (tent reconstruction, u wrapping)."""
    return _remap_all(pixels, size, _cv2().INTER_LINEAR)


#: Weight of the centre sample in the area filter's 5-point rule (corners share the rest).
CENTRE_WEIGHT = 2.0 / 3.0


def polar_footprint_px(elevation: np.ndarray, size: int, width: int) -> np.ndarray:
    """Azimuthal extent, in panorama columns, of a polar-face texel at ``elevation`` (rad).

    A texel at distance ``rho = cot(theta)`` from the polar face centre spans
    ``(2/N) / sqrt(1 + rho^2)`` radians tangentially; a panorama column there spans
    ``cos(theta) 2 pi / W``; the ratio is ``W tan|theta| / (pi N)`` (1.27 px at 45° for
    N = W/4, growing without bound toward the pole).
    """
    return width * np.tan(np.abs(elevation)) / (math.pi * size)


def _blur_rows(cap: np.ndarray, kernel: np.ndarray) -> None:
    """Box-blur each row of ``cap`` in place along the (wrapping) azimuth, row ``r`` with the
    odd width ``kernel[r]`` (``cv2.blur``: running sums, cost independent of the width);
    kernels of half the circle or more give the row mean."""
    cv2 = _cv2()
    width = cap.shape[1]
    whole = np.flatnonzero(kernel >= width // 2)
    if whole.size:
        cap[whole] = cap[whole].mean(axis=1, keepdims=True)
    for k in np.unique(kernel[(kernel >= 3) & (kernel < width // 2)]):
        band = np.flatnonzero(kernel == k)
        lo, hi = int(band.min()), int(band.max()) + 1  # contiguous: the kernel is monotone in the row
        half = int(k) // 2
        for start in range(lo, hi, _BLUR_CHUNK_ROWS):  # rows are independent: same values, small temporaries
            sub = cap[start:min(hi, start + _BLUR_CHUNK_ROWS)]
            padded = np.concatenate([sub[:, width - half:], sub, sub[:, :half]], axis=1)  # wrap
            sub[...] = cv2.blur(padded, (int(k), 1), borderType=cv2.BORDER_REPLICATE)[:, half:half + width]


def _polar_patch(pixels: np.ndarray, size: int, centre_v: np.ndarray, pole: str = "py") -> tuple[slice, np.ndarray] | None:
    """The azimuthal prefilter of the polar face ``pole`` ("py" or "ny"), restricted to where it acts.

    A polar-face texel spans :func:`polar_footprint_px` columns; rows whose half-extent
    rounds to a box of 3+ columns are blurred (:func:`_blur_rows`). Those rows are seen only
    by a central square of the face, so only that square is resampled again, from the
    blurred top (+Y) or bottom (-Y) row band (``centre_v``: +Y's texel-centre rows; -Y's
    are their mirror). Returns (square's index range, band), or None when no row needs it;
    one pole at a time, so only one band (90 MB at 8K) is held.
    """
    height, width = pixels.shape[:2]
    elevation = frame.row_elevations(height)[: height // 2]
    ladder = np.round(1.25 ** np.arange(64)).astype(int) | 1  # few distinct odd kernels
    half_extent = polar_footprint_px(elevation, size, width) / 2.0
    kernel = ladder[np.clip(np.searchsorted(ladder, half_extent), 0, ladder.size - 1)]
    blurred_rows = int(np.count_nonzero(kernel >= 3))
    if blurred_rows == 0:
        return None
    inside = np.flatnonzero((centre_v < blurred_rows).any(axis=0))
    if inside.size == 0:
        return None
    square = slice(int(inside[0]), int(inside[-1]) + 1)
    band = slice(square.start, square.stop + 1)  # the corner grid has one more point
    rows = min(height, int(math.ceil(float(centre_v[band, band].max()))) + 3)
    band_pixels = pixels[:rows].copy() if pole == "py" else pixels[height - rows:].copy()
    kernels = kernel[:rows] if rows <= kernel.size else np.pad(kernel, (0, rows - kernel.size), constant_values=1)
    _blur_rows(band_pixels if pole == "py" else band_pixels[::-1], kernels)
    return square, band_pixels


@functools.lru_cache(maxsize=4)
def _downsample_weights(size: int, scale: int) -> tuple[np.ndarray, np.ndarray]:
    """Sub-texel solid angles of an ``N s`` face and their per-texel sums, for a
    solid-angle-weighted box downsample by ``s`` (flux-exact on the fine grid)."""
    cv2 = _cv2()
    fine = texel_solid_angles(size * scale).astype(np.float32)
    coarse = cv2.resize(fine, (size, size), interpolation=cv2.INTER_AREA)
    return np.repeat(fine[:, :, None], 3, axis=2), np.repeat(coarse[:, :, None], 3, axis=2)


def _faces_area(pixels: np.ndarray, size: int, targets: list[np.ndarray | None] | None = None) -> list[np.ndarray]:
    """Area filter: each texel averages the (bilinearly reconstructed) panorama over its square.

    Per (sub-)texel, a 5-point cubature of the mean over the square: ``(2/3) f(centre) +
    (1/12) sum f(corners)``. Its weights reproduce the box's mean and per-axis variance
    (corner offsets ±h/2 in a square of side h: ``4 (1/12) (h/2)^2 = h^2 / 12``); corners
    are shared by neighbouring texels, so the cost is two remaps per face. Faces smaller
    than W/4 (several panorama pixels per texel) are built at ``s = ceil(W / 4N)`` times
    the size and reduced with solid-angle weights, so the sub-texel spacing stays near
    one panorama pixel and flux is kept. On the polar faces, where a texel spans many
    columns near the pole, each panorama row is first box-blurred along the azimuth over
    half the texel's extent (:func:`_polar_patch`). Input ``(H, W, 3) float32``, any real
    values; output six ``(N, N, 3)`` float32.
    """
    cv2 = _cv2()
    height, width = pixels.shape[:2]
    scale = max(1, math.ceil(width / (4.0 * size) - 1e-9))
    fine = size * scale
    centre_maps, corner_maps_ = face_maps(fine, width, height), corner_maps(fine, width, height)
    release_freed_memory()
    faces: dict[str, np.ndarray] = {}
    # scratch reused by the faces (a fresh image-sized array per face costs more in page faults
    # than the arithmetic): the corner samples, overwritten by their 2x2 sums (cv2.boxFilter reads row
    # i+1 before writing row i), and the centre samples a row band at a time (texels are independent).
    centre = np.empty((min(fine, _AREA_BAND_ROWS), fine, 3), np.float32)
    corner = np.empty(corner_maps_[0][0].shape + (3,), np.float32)
    for index in (2, 3, 0, 1, 4, 5):  # the polar faces (and their bands) first, while the output is mostly untouched
        name, (cu, cv), (ku, kv) = FACES[index], centre_maps[index], corner_maps_[index]
        cv2.remap(pixels, ku, kv, cv2.INTER_LINEAR, dst=corner, borderMode=cv2.BORDER_WRAP)
        patch = _polar_patch(pixels, fine, centre_maps[FACES.index("py")][1], name) if name in ("py", "ny") else None
        square, source = patch if patch is not None else (slice(0, 0), pixels)
        offset = np.float32(height - source.shape[0] if name == "ny" else 0.0)
        if patch is not None:
            band = slice(square.start, square.stop + 1)
            corner[band, band] = cv2.remap(source, np.ascontiguousarray(ku[band, band]), np.ascontiguousarray(kv[band, band] - offset), cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)
        box = cv2.boxFilter(corner, -1, (2, 2), dst=corner, normalize=False, anchor=(0, 0), borderType=cv2.BORDER_REPLICATE)
        target = None if targets is None or scale > 1 else targets[index]
        face = np.empty((fine, fine, 3), np.float32) if target is None else target  # half: the caller checked the range
        for lo in range(0, fine, centre.shape[0]):
            rows = slice(lo, min(fine, lo + centre.shape[0]))
            samples = centre[: rows.stop - lo]
            cv2.remap(pixels, cu[rows], cv[rows], cv2.INTER_LINEAR, dst=samples, borderMode=cv2.BORDER_WRAP)
            inner = slice(max(lo, square.start), min(rows.stop, square.stop))  # this band's part of the polar square
            if inner.start < inner.stop:
                samples[inner.start - lo : inner.stop - lo, square] = cv2.remap(source, np.ascontiguousarray(cu[inner, square]), np.ascontiguousarray(cv[inner, square] - offset), cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)
            out = cv2.addWeighted(samples, CENTRE_WEIGHT, box[rows, :fine], (1.0 - CENTRE_WEIGHT) / 4.0, 0.0, dst=face[rows], dtype=cv2.CV_16F if face.dtype == np.float16 else cv2.CV_32F)
            if not np.shares_memory(out, face):  # OpenCV could not write into the view
                face[rows] = out
        del patch, source  # the polar band is freed before the other pole's is made
        release_freed_memory()
        if scale > 1:
            fine_omega, coarse_omega = _downsample_weights(size, scale)
            face = cv2.resize(face * fine_omega, (size, size), interpolation=cv2.INTER_AREA) / coarse_omega
        faces[name] = face
    return [faces[name] for name in FACES]


#: Rows of the area filter's centre samples resampled at a time (2048-px faces: 6 MB of scratch).
_AREA_BAND_ROWS = 256
#: Rows blurred per ``cv2.blur`` call in :func:`_blur_rows` (bounds its temporaries: 6 MB at 8K).
_BLUR_CHUNK_ROWS = 64

#: Filters of :func:`equirect_to_cube` (``CubemapParams.filter``).
METHODS = {"area": _faces_area, "bilinear": _faces_bilinear, "nearest": _faces_nearest}


def prepare(width: int, height: int, params: CubemapParams | None = None) -> None:
    """Compute and cache the resampling maps for a ``width x height`` panorama, e.g. in a
    thread while the panorama is being decoded (the maps depend only on the sizes)."""
    params = params or CubemapParams()
    size = params.resolved_face_size(width)
    if params.filter == "area":
        fine = size * max(1, math.ceil(width / (4.0 * size) - 1e-9))
        face_maps(fine, width, height)
        corner_maps(fine, width, height)
    else:
        face_maps(size, width, height)


def _check_panorama(pixels: np.ndarray) -> np.ndarray:
    array = np.asarray(pixels)
    if array.ndim != 3 or array.shape[2] != 3 or array.shape[0] < 1 or array.shape[1] < 1:
        raise ImageShapeError(f"panorama must be an (H, W, 3) array, got shape {array.shape}")
    return np.ascontiguousarray(array, dtype=np.float32)


def equirect_to_cube(pixels: np.ndarray, params: CubemapParams | None = None) -> CubemapResult:
    """Resample an equirectangular panorama ``(H, W, 3)`` (envlight-v1) into six cube faces.

    Texel directions follow the OpenGL/KTX formulas of :mod:`envlight.cubeface` mapped to the
    panorama by ``cube (x, y, z) = envlight (x, y, -z)`` and
    :func:`envlight.frame.direction_to_pixel`. Values keep the input's units (linear
    light); with ``area`` the solid-angle-weighted sum (energy) is preserved.
    """
    params = params or CubemapParams()
    array = _check_panorama(pixels)
    height, width = array.shape[:2]
    size = params.resolved_face_size(width)
    faces = METHODS[params.filter](array, size)
    return CubemapResult(tuple(faces), params, size, (width, height))


# --------------------------------------------------------------------------- layouts


def _cells(layout: str) -> dict[str, tuple[int, int]]:
    return {"hcross": HCROSS_CELLS, "vcross": VCROSS_CELLS}.get(layout) or {name: (k, 0) for k, name in enumerate(FACES)}


def _store(target: np.ndarray, face: np.ndarray) -> None:
    """Copy ``face`` into ``target`` (a view), clamping to ±65504 when ``target`` is half."""
    if target.dtype == np.float16 and not (-HALF_MAX <= float(face.min()) and float(face.max()) <= HALF_MAX):
        np.clip(face, -HALF_MAX, HALF_MAX, out=target, casting="same_kind")  # also for NaN (kept)
    else:
        target[...] = face


def to_half(array: np.ndarray) -> np.ndarray:
    """``array`` as float16, clamped to ±65504 (NaN kept), with no float32 temporaries."""
    half = np.empty(np.shape(array), np.float16)
    _store(half, np.asarray(array))
    return half


def assemble(
    faces: tuple[np.ndarray, ...] | list[np.ndarray],
    layout: str = "hcross",
    *,
    vcross_style: str = "rotated",
    dtype: type = np.float32,
) -> np.ndarray | dict[str, np.ndarray]:
    """Place six faces (:data:`FACES` order, each ``(N, N, C)``) into ``layout``.

    ``hcross``/``vcross``/``strip`` return one ``(rows N, cols N, C)`` array with empty
    cells 0; ``faces`` returns ``{name: face}``. ``dtype=np.float16`` clamps to ±65504.
    """
    check_choice("layout", layout, LAYOUTS)
    check_choice("vcross_style", vcross_style, VCROSS_STYLES)
    if len(faces) != 6:
        raise ImageShapeError(f"a cube map has 6 faces, got {len(faces)}")
    size = faces[0].shape[0]
    channels = faces[0].shape[2]
    if layout == "faces":
        out = {}
        for name, face in zip(FACES, faces):
            out[name] = np.empty(face.shape, dtype=dtype)
            _store(out[name], face)
        return out
    cols, rows = LAYOUT_GRID[layout]
    image = np.zeros((rows * size, cols * size, channels), dtype=dtype)
    for name, face in zip(FACES, faces):
        col, row = _cells(layout)[name]
        if layout == "vcross" and name == "nz" and vcross_style == "rotated":
            face = face[::-1, ::-1]
        _store(image[row * size:(row + 1) * size, col * size:(col + 1) * size], face)
    return image


def detect_layout(width: int, height: int) -> str:
    """The layout an image of this size must be: 4:3 hcross, 3:4 vcross, 6:1 strip."""
    for layout, (cols, rows) in LAYOUT_GRID.items():
        if width * rows == height * cols and width % cols == 0:
            return layout
    raise ImageShapeError(
        f"{width}x{height} is not a cube map layout (hcross 4:3, vcross 3:4, strip 6:1, or six square faces)"
    )


def split(image: np.ndarray, layout: str, *, vcross_style: str = "rotated") -> tuple[np.ndarray, ...]:
    """Inverse of :func:`assemble` for one-image layouts: six ``(N, N, C)`` faces (copies)."""
    check_choice("layout", layout, ("hcross", "vcross", "strip"))
    check_choice("vcross_style", vcross_style, VCROSS_STYLES)
    array = np.asarray(image)
    cols, rows = LAYOUT_GRID[layout]
    height, width = array.shape[:2]
    if width % cols or height % rows or width // cols != height // rows:
        raise ImageShapeError(f"{width}x{height} is not a {layout} layout ({cols}N x {rows}N)")
    size = width // cols
    faces = []
    for name in FACES:
        col, row = _cells(layout)[name]
        face = array[row * size:(row + 1) * size, col * size:(col + 1) * size]
        if layout == "vcross" and name == "nz" and vcross_style == "rotated":
            face = face[::-1, ::-1]
        faces.append(np.array(face, dtype=np.float32))
    return tuple(faces)


def equirect_to_layout(
    pixels: np.ndarray, params: CubemapParams | None = None, *, dtype: type = np.float16
) -> tuple[np.ndarray | dict[str, np.ndarray], dict[str, str], int]:
    """:func:`equirect_to_cube` then :func:`assemble` into ``params.layout``, in one step.

    Returns (image, or ``{face: image}`` for ``faces``; the EXR header attributes; face
    size). With the area filter and ``dtype=np.float16``, faces are written straight into
    the half-float layout (no float32 copy) when the panorama is within ±65504 — the
    filter's weights are positive and sum to 1, so its output stays within the input's
    range. Same values as the two-step route.
    """
    params = params or CubemapParams()
    array = _check_panorama(pixels)
    height, width = array.shape[:2]
    size = params.resolved_face_size(width)
    fused = (
        params.filter == "area"
        and dtype == np.float16
        and params.layout != "faces"
        and -HALF_MAX <= float(array.min()) and float(array.max()) <= HALF_MAX
    )
    if not fused:
        result = equirect_to_cube(array, params)
        return assemble(result.faces, params.layout, vcross_style=params.vcross_style, dtype=dtype), result.attributes(), size
    cols, rows = LAYOUT_GRID[params.layout]
    image = np.zeros((rows * size, cols * size, 3), dtype=np.float16)
    targets: list[np.ndarray | None] = []
    for name in FACES:
        col, row = _cells(params.layout)[name]
        rotated = params.layout == "vcross" and name == "nz" and params.vcross_style == "rotated"
        targets.append(None if rotated else image[row * size:(row + 1) * size, col * size:(col + 1) * size])
    faces = _faces_area(array, size, targets)
    for name, face, target in zip(FACES, faces, targets):
        if target is None or not np.shares_memory(face, image):  # the rotated cell, or OpenCV did not write in place
            col, row = _cells(params.layout)[name]
            _store(image[row * size:(row + 1) * size, col * size:(col + 1) * size], face if target is not None else face[::-1, ::-1] if params.layout == "vcross" and name == "nz" and params.vcross_style == "rotated" else face)
    attributes = layout_attributes(params.layout, params.vcross_style, params.filter, size)
    return image, attributes, size


# --------------------------------------------------------------------------- inverse

#: Filters of :func:`cube_to_equirect`.
INVERSE_METHODS = ("bilinear", "nearest")


def equirect_width(face_size: int, width: int | None = None) -> int:
    """The panorama width :func:`cube_to_equirect` makes from faces of ``face_size`` texels:
    ``width`` when given, else ``4 N`` capped at :data:`envlight.limits.MAX_EQUIRECT_WIDTH`."""
    return int(width or min(4 * face_size, MAX_EQUIRECT_WIDTH))


def cube_to_equirect(
    faces: tuple[np.ndarray, ...] | list[np.ndarray],
    width: int | None = None,
    *,
    filter: str = "bilinear",
) -> np.ndarray:
    """Resample six faces (:data:`FACES` order, ``(N, N, 3)``) back to a ``(W/2, W, 3)``
    equirectangular panorama (envlight-v1), ``width`` default ``4 N`` capped at
    :data:`envlight.limits.MAX_EQUIRECT_WIDTH` (8192; also the largest allowed).

    Each panorama pixel centre (:func:`envlight.frame.direction_grid`) is looked up on its
    face (:func:`envlight.cubeface.envlight_to_face_texel`) with bilinear or nearest sampling; samples within
    half a texel of a face edge are clamped to that face (no bleeding between faces).
    """
    cv2 = _cv2()
    check_choice("filter", filter, INVERSE_METHODS)
    if len(faces) != 6 or any(f.shape != faces[0].shape for f in faces) or faces[0].shape[0] != faces[0].shape[1]:
        raise ImageShapeError("cube_to_equirect needs 6 square faces of the same shape")
    size = faces[0].shape[0]
    width = equirect_width(size, width)
    if width < 2 or width % 2 or width > MAX_EQUIRECT_WIDTH:
        raise ParameterError(f"width={width!r} must be an even number in [2, {MAX_EQUIRECT_WIDTH}]")
    height = width // 2
    atlas = np.concatenate([np.asarray(f, dtype=np.float32) for f in faces], axis=1)
    interpolation = cv2.INTER_LINEAR if filter == "bilinear" else cv2.INTER_NEAREST
    out = np.empty((height, width, atlas.shape[2]), np.float32)
    # bands of rows: the float64 direction and texel maps cost ≈ 170 B a pixel, too much for
    # a large panorama at once (docs/robustness.md, limits)
    elevation = frame.row_elevations(height)
    azimuth = frame.column_azimuths(width)
    rows = max(1, EQUIRECT_BAND_PIXELS // width)
    for top in range(0, height, rows):
        band = elevation[top : top + rows]
        directions = np.empty((band.size, width, 3), np.float64)
        directions[..., 0] = np.sin(azimuth)[None, :] * np.cos(band)[:, None]
        directions[..., 1] = np.sin(band)[:, None]
        directions[..., 2] = -np.cos(azimuth)[None, :] * np.cos(band)[:, None]
        face, i, j = envlight_to_face_texel(directions, size)
        map_x = (face * size + np.clip(i, 0.0, size - 1.0)).astype(np.float32)
        map_y = np.clip(j, 0.0, size - 1.0).astype(np.float32)
        out[top : top + band.size] = cv2.remap(atlas, map_x, map_y, interpolation, borderMode=cv2.BORDER_REPLICATE).reshape(band.size, width, -1)
    return out


#: Panorama pixels :func:`cube_to_equirect` maps at a time (≈ 170 MB of scratch).
EQUIRECT_BAND_PIXELS = 1 << 20
