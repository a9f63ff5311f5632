"""Offline preview: what a rig simulates, beside what the panorama itself would give.

envlight's stand-in for the thesis's Unity real-time phase (§4.5: SH/ambient, cubemap
reflections, shadow catcher). Pure numpy ray casting, no GPU: a diffuse sphere and a mirror
sphere resting on a shadow-catcher floor, composited into a perspective view of the
panorama. The left half is lit by the rig (directional lights — with hard or soft shadows
as its ``effects`` block decides — plus the SH ambient, the mirror reflecting the panorama
when the rig ships a cubemap, else the SH); the right half by the full panorama
(image-based reference: diffuse by brute-force integration, floor shadows by testing
sampled panorama directions against the spheres).

Scene (envlight-v1 world frame, y up, floor ``y = 0``): unit spheres at ``(∓1.25, 1, 0)``
(diffuse left, mirror right), camera at ``(0, 2, 6)`` looking at ``(0, 0.7, 0)``, i.e.
toward −Z, the panorama's centre. The floor shows the panorama seen along each ray
(its real floor) multiplied by the shadow matte ``visible / unoccluded irradiance``.
Inter-reflections and sphere-on-sphere shadows are not simulated on either side.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from envlight.ambient import sh_basis, sh_irradiance
from envlight.draw import display_image
from envlight.errors import InputError, ParameterError, check_range
from envlight.evaluate import downsample_truth
from envlight.frame import LUMA_REC709, as_radiance, direction_grid, direction_to_pixel, row_solid_angles

SPHERE_RADIUS = 1.0
DIFFUSE_CENTRE = np.array([-1.25, 1.0, 0.0])
MIRROR_CENTRE = np.array([1.25, 1.0, 0.0])
CAMERA = np.array([0.0, 2.0, 6.0])
TARGET = np.array([0.0, 0.7, 0.0])


@dataclass(frozen=True)
class PreviewParams:
    """Parameters of :func:`render_preview`.

    width, height: size of each half in pixels. fov_deg: horizontal field of view.
    albedo: diffuse sphere reflectance. mirror_reflectance: mirror sphere reflectance.
    soft_samples: directions sampled over a soft-shadow light's disc.
    coarse_width: width of the coarse panorama used for reference lighting (its brightest
    ``bright_samples`` pixels of a ``fine_width`` copy are kept as separate directions, so a
    sun's shadow stays sharp). gap: pixels between the halves.
    """
    width: int = 640
    height: int = 360
    fov_deg: float = 50.0
    albedo: float = 0.8
    mirror_reflectance: float = 0.9
    soft_samples: int = 32
    coarse_width: int = 64
    fine_width: int = 512
    bright_samples: int = 1024
    gap: int = 4

    def __post_init__(self) -> None:
        for name in ("width", "height", "soft_samples", "coarse_width", "fine_width", "bright_samples"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1:
                raise ParameterError(f"{name}={value!r} must be an integer >= 1")
        if not isinstance(self.gap, int) or self.gap < 0:
            raise ParameterError(f"gap={self.gap!r} must be an integer >= 0")
        check_range("fov_deg", self.fov_deg, 1.0, 170.0)
        check_range("albedo", self.albedo, 0.0, 1.0)
        check_range("mirror_reflectance", self.mirror_reflectance, 0.0, 1.0)


@dataclass(frozen=True)
class Preview:
    """Both renders (linear radiance, ``(h, w, 3)`` float32) and the side-by-side picture."""

    rig: np.ndarray
    reference: np.ndarray
    image: np.ndarray  # (h, 2w + gap, 3) uint8 sRGB, rig left, panorama right


@dataclass(frozen=True)
class _Hits:
    """Per-pixel ray casting result of the fixed scene."""

    directions: np.ndarray  # (h, w, 3) camera ray directions
    kind: np.ndarray  # (h, w) 0 background, 1 diffuse sphere, 2 mirror sphere, 3 floor
    points: np.ndarray  # (h, w, 3) hit points
    normals: np.ndarray  # (h, w, 3) sphere normals (zero elsewhere)


def camera_rays(width: int, height: int, fov_deg: float) -> np.ndarray:
    """Unit ray directions ``(height, width, 3)`` of a pinhole camera at :data:`CAMERA`
    looking at :data:`TARGET` (y up; image right = world +X when looking along −Z)."""
    forward = TARGET - CAMERA
    forward = forward / np.linalg.norm(forward)
    right = np.cross(forward, [0.0, 1.0, 0.0])
    right = right / np.linalg.norm(right)
    up = np.cross(right, forward)
    half = np.tan(np.radians(fov_deg) / 2.0)
    x = (2.0 * (np.arange(width) + 0.5) / width - 1.0) * half
    y = (1.0 - 2.0 * (np.arange(height) + 0.5) / height) * half * height / width
    rays = forward + x[None, :, None] * right + y[:, None, None] * up
    return rays / np.linalg.norm(rays, axis=-1, keepdims=True)


def ray_sphere(origin: np.ndarray, directions: np.ndarray, centre: np.ndarray, radius: float) -> np.ndarray:
    """Distance along unit ``directions`` ``(..., 3)`` from ``origin`` to the first hit of a
    sphere: ``t = −b − sqrt(b² − c)``, ``b = d·(o − C)``, ``c = |o − C|² − R²``; ``inf`` on a miss."""
    oc = np.asarray(origin, dtype=np.float64) - centre
    b = directions @ oc
    c = float(oc @ oc) - radius * radius
    disc = b * b - c
    t = -b - np.sqrt(np.maximum(disc, 0.0))
    return np.where((disc > 0.0) & (t > 1e-9), t, np.inf)


def cast(params: PreviewParams) -> _Hits:
    """Cast the camera's rays into the scene (spheres and the floor ``y = 0``)."""
    rays = camera_rays(params.width, params.height, params.fov_deg)
    t_diffuse = ray_sphere(CAMERA, rays, DIFFUSE_CENTRE, SPHERE_RADIUS)
    t_mirror = ray_sphere(CAMERA, rays, MIRROR_CENTRE, SPHERE_RADIUS)
    dy = rays[..., 1]
    t_floor = np.where(dy < -1e-9, -CAMERA[1] / np.where(dy < -1e-9, dy, -1.0), np.inf)
    stack = np.stack([np.full_like(t_floor, np.inf), t_diffuse, t_mirror, t_floor], axis=-1)
    stack[..., 0] = np.where(np.isinf(stack[..., 1:]).all(axis=-1), 0.0, np.inf)
    kind = np.argmin(stack, axis=-1)
    t = np.where(kind == 0, 0.0, np.min(stack[..., 1:], axis=-1))
    points = CAMERA + rays * t[..., None]
    normals = np.zeros_like(points)
    for k, centre in ((1, DIFFUSE_CENTRE), (2, MIRROR_CENTRE)):
        mask = kind == k
        normals[mask] = (points[mask] - centre) / SPHERE_RADIUS
    return _Hits(directions=rays, kind=kind, points=points, normals=normals)


def lookup(pixels: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """Radiance of an equirect panorama along ``directions`` ``(..., 3)`` (nearest pixel, envlight-v1)."""
    h, w = pixels.shape[:2]
    u, v = direction_to_pixel(directions, w, h)
    col = np.mod(np.rint(u).astype(np.int64), w)
    row = np.clip(np.rint(v).astype(np.int64), 0, h - 1)
    return np.asarray(pixels, dtype=np.float32)[row, col].astype(np.float64)


def environment_samples(pixels: np.ndarray, params: PreviewParams) -> tuple[np.ndarray, np.ndarray]:
    """The panorama as directional samples ``(directions (n, 3), L·Ω (n, 3))``.

    The ``bright_samples`` brightest pixels of a ``fine_width`` copy (e.g. a sun) are kept as
    their own directions; the rest is area-downsampled to ``coarse_width`` columns. The sum
    of the weights is the panorama's ``∫ L dω`` (area downsampling keeps each cell's integral).
    """
    fine = downsample_truth(np.asarray(pixels, dtype=np.float32), params.fine_width)
    h, w = fine.shape[:2]
    omega = row_solid_angles(h, w)
    energy = (fine.astype(np.float64) @ LUMA_REC709) * omega[:, None]
    count = min(params.bright_samples, energy.size)
    flat = np.argsort(energy.ravel())[::-1][:count]
    # only pixels that stand out (10× the mean cell energy) are worth their own sample
    flat = flat[energy.ravel()[flat] > 10.0 * float(np.mean(energy))]
    rows, cols = np.unravel_index(flat, (h, w))
    grid = direction_grid(h, w, dtype=np.float64)
    bright_dirs = grid[rows, cols]
    bright_weights = fine[rows, cols].astype(np.float64) * omega[rows][:, None]
    rest = fine.copy()
    rest[rows, cols] = 0.0
    coarse = downsample_truth(rest, params.coarse_width)
    ch, cw = coarse.shape[:2]
    coarse_dirs = direction_grid(ch, cw, dtype=np.float64).reshape(-1, 3)
    coarse_weights = (coarse.astype(np.float64) * row_solid_angles(ch, cw)[:, None, None]).reshape(-1, 3)
    return np.concatenate([bright_dirs, coarse_dirs]), np.concatenate([bright_weights, coarse_weights])


def occluded(points: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """Whether a ray from each of ``points`` ``(P, 3)`` along each of ``directions`` ``(D, 3)``
    hits a sphere: the direction lies within the sphere's cap seen from the point,
    ``(C − P)·d > |C − P| cos α`` with ``sin α = R / |C − P|``. Returns ``(P, D)`` bool."""
    out = np.zeros((points.shape[0], directions.shape[0]), dtype=bool)
    dirs = np.ascontiguousarray(directions.T, dtype=np.float32)  # float32: faster, ample for a mask
    for centre in (DIFFUSE_CENTRE, MIRROR_CENTRE):
        to_centre = centre - points
        distance = np.linalg.norm(to_centre, axis=1)
        cos_alpha = np.sqrt(np.maximum(0.0, 1.0 - (SPHERE_RADIUS / np.maximum(distance, SPHERE_RADIUS)) ** 2))
        out |= (to_centre.astype(np.float32) @ dirs) > (distance * cos_alpha).astype(np.float32)[:, None]
    return out


def _cone_directions(direction: np.ndarray, radius_deg: float, count: int) -> np.ndarray:
    """``count`` directions spread uniformly (Fibonacci spiral, area-uniform) over the disc of
    angular radius ``radius_deg`` around unit ``direction``."""
    direction = np.asarray(direction, dtype=np.float64)
    helper = np.array([1.0, 0.0, 0.0]) if abs(direction[0]) < 0.9 else np.array([0.0, 0.0, 1.0])
    a = np.cross(direction, helper)
    a /= np.linalg.norm(a)
    b = np.cross(direction, a)
    i = np.arange(count) + 0.5
    cos_max = np.cos(np.radians(radius_deg))
    cos_t = 1.0 - (1.0 - cos_max) * i / count
    sin_t = np.sqrt(np.maximum(0.0, 1.0 - cos_t * cos_t))
    phi = i * np.pi * (3.0 - np.sqrt(5.0))
    dirs = cos_t[:, None] * direction + sin_t[:, None] * (np.cos(phi)[:, None] * a + np.sin(phi)[:, None] * b)
    return dirs / np.linalg.norm(dirs, axis=1, keepdims=True)


def _shade(hits: _Hits, pixels: np.ndarray, diffuse: np.ndarray, mirror: np.ndarray, matte: np.ndarray, params: PreviewParams) -> np.ndarray:
    """Composite: background and floor from the panorama (floor × matte), spheres shaded."""
    out = lookup(pixels, hits.directions)
    floor = hits.kind == 3
    out[floor] *= matte[:, None]
    out[hits.kind == 1] = params.albedo / np.pi * diffuse
    out[hits.kind == 2] = params.mirror_reflectance * mirror
    return out.astype(np.float32)


def _reflected(hits: _Hits, kind: int) -> np.ndarray:
    d = hits.directions[hits.kind == kind]
    n = hits.normals[hits.kind == kind]
    return d - 2.0 * np.sum(d * n, axis=1, keepdims=True) * n


def rig_effects(document: dict[str, Any]) -> dict[str, Any] | None:
    """A rig's ``effects`` block as :func:`render_rig` reads it (None when absent), or an
    InputError naming the malformed field (``effects.lights`` a list of objects whose
    ``shadow`` is none/hard/soft; ``effects.shadows``/``effects.reflections`` objects;
    ``effective_radius_deg`` null or a number in [0, 180])."""

    effects = document.get("effects")
    if effects is None:
        return None
    if not isinstance(effects, dict):
        raise InputError("rig: effects must be an object")
    records = effects.get("lights", [])
    if not isinstance(records, list) or not all(isinstance(r, dict) and r.get("shadow", "none") in ("none", "hard", "soft") for r in records):
        raise InputError("rig: effects.lights must be a list of objects with shadow 'none', 'hard' or 'soft'")
    for name in ("shadows", "reflections"):
        if not isinstance(effects.get(name, {}), dict):
            raise InputError(f"rig: effects.{name} must be an object")
    radius = effects.get("shadows", {}).get("effective_radius_deg")
    if radius is not None and (isinstance(radius, bool) or not isinstance(radius, (int, float)) or not 0.0 <= radius <= 180.0):
        raise InputError(f"rig: effects.shadows.effective_radius_deg={radius!r} is not a number in [0, 180]")
    return effects


def render_rig(document: dict[str, Any], pixels: np.ndarray, params: PreviewParams = PreviewParams(), *, hits: _Hits | None = None) -> np.ndarray:
    """The scene lit by a rig document (``lights.json``), linear ``(h, w, 3)`` float32.

    Diffuse sphere: ``E(n) = Σ_l E_l max(0, n·d_l) + E_SH(n)`` (directional lights + order-2
    SH, Ramamoorthi & Hanrahan 2001 eq. 8), radiance ``albedo/π · E``. Mirror: the panorama
    along the reflected ray if the rig ships a cubemap (``effects.reflections.cubemap``, true
    when absent), else the SH radiance ``Σ c_i Y_i(r)``. Floor matte:
    ``1 − Σ_casters E_l max(0, d_y) · occluded fraction / E_unoccluded(up)``, the occluded
    fraction over ``soft_samples`` directions of the light's disc (the key light's
    ``effects.shadows.effective_radius_deg`` when given, else its ``angular_radius_deg``)
    for a soft shadow, the light's own direction for a hard one. Lights cast shadows as ``effects.lights`` says;
    without an ``effects`` block every light casts a hard shadow (thesis behaviour).
    """
    hits = cast(params) if hits is None else hits
    sh = np.asarray(document["ambient"]["sh"], dtype=np.float64)
    lights = document.get("lights", [])
    effects = rig_effects(document)
    shadows = [r.get("shadow", "none") for r in effects.get("lights", [])] if effects else ["hard"] * len(lights)
    shadows += ["none"] * (len(lights) - len(shadows))
    normals = hits.normals[hits.kind == 1]
    diffuse = sh_irradiance(sh, normals)
    floor_points = hits.points[hits.kind == 3]
    unoccluded = float(sh_irradiance(sh, np.array([0.0, 1.0, 0.0])) @ LUMA_REC709)
    lost = np.zeros(floor_points.shape[0])
    for index, (light, shadow) in enumerate(zip(lights, shadows)):
        d = np.asarray(light["direction"], dtype=np.float64)
        e = np.asarray(light["irradiance"], dtype=np.float64)
        diffuse += np.maximum(normals @ d, 0.0)[:, None] * e[None, :]
        cosine = max(float(d[1]), 0.0)
        unoccluded += float(e @ LUMA_REC709) * cosine
        if shadow == "none" or cosine == 0.0 or floor_points.size == 0:
            continue
        if shadow == "soft":
            radius = float(light.get("angular_radius_deg", 0.0))
            if effects and effects.get("shadows", {}).get("key_light") == index and effects["shadows"].get("effective_radius_deg"):
                radius = float(effects["shadows"]["effective_radius_deg"])  # the size the penumbra was judged on
            directions = _cone_directions(d, radius, params.soft_samples)
        else:
            directions = d[None, :]
        lost += float(e @ LUMA_REC709) * cosine * occluded(floor_points, directions).mean(axis=1)
    matte = np.clip(1.0 - lost / unoccluded, 0.0, 1.0) if unoccluded > 0.0 else np.ones_like(lost)
    reflected = _reflected(hits, 2)
    cubemap = True if not effects else bool(effects.get("reflections", {}).get("cubemap", True))
    mirror = lookup(pixels, reflected) if cubemap else np.maximum(sh_basis(reflected) @ sh, 0.0)
    return _shade(hits, pixels, diffuse, mirror, matte, params)


def render_reference(pixels: np.ndarray, params: PreviewParams = PreviewParams(), *, hits: _Hits | None = None) -> np.ndarray:
    """The scene lit by the full panorama (image-based reference), linear ``(h, w, 3)``.

    Diffuse sphere: ``E(n) = Σ_s L_s Ω_s max(0, n·ω_s)`` over :func:`environment_samples`.
    Mirror: the panorama along the reflected ray. Floor matte:
    ``Σ_s w_s max(0, ω_s,y) [not occluded] / Σ_s w_s max(0, ω_s,y)`` with ``w_s`` the
    luminance of ``L_s Ω_s`` (:func:`occluded`).
    """
    hits = cast(params) if hits is None else hits
    directions, weights = environment_samples(pixels, params)
    normals = hits.normals[hits.kind == 1]
    diffuse = np.zeros((normals.shape[0], 3))
    dirs32, weights32 = directions.T.astype(np.float32), weights.astype(np.float32)  # float32: faster here
    for start in range(0, normals.shape[0], 2048):
        diffuse[start:start + 2048] = np.maximum(normals[start:start + 2048].astype(np.float32) @ dirs32, 0.0) @ weights32
    upper = directions[:, 1] > 0.0
    up_dirs = directions[upper]
    up_weights = (weights[upper] @ LUMA_REC709) * up_dirs[:, 1]
    total = float(np.sum(up_weights))
    floor_points = hits.points[hits.kind == 3]
    matte = np.ones(floor_points.shape[0])
    if total > 0.0:
        w32 = (up_weights / total).astype(np.float32)
        # Cull: every sphere point is at most 2R high and at least ρ − R away horizontally
        # from a floor point at horizontal distance ρ from its centre, so only directions
        # up to atan(2R / (ρ − R)) can be blocked there. Points go nearest first, in chunks.
        rho = np.min([np.hypot(floor_points[:, 0] - c[0], floor_points[:, 2] - c[2]) for c in (DIFFUSE_CENTRE, MIRROR_CENTRE)], axis=0)
        order = np.argsort(rho)
        elevation = np.arcsin(np.clip(up_dirs[:, 1], -1.0, 1.0))
        for start in range(0, order.size, 1024):
            chunk = order[start:start + 1024]
            reach = np.arctan2(2.0 * SPHERE_RADIUS, max(float(rho[chunk[0]]) - SPHERE_RADIUS, 0.0))
            near = elevation <= reach
            if not near.any():
                continue
            blocked = occluded(floor_points[chunk], up_dirs[near])
            matte[chunk] = 1.0 - blocked.view(np.uint8).astype(np.float32) @ w32[near]
    mirror = lookup(pixels, _reflected(hits, 2))
    return _shade(hits, pixels, diffuse, mirror, np.clip(matte, 0.0, 1.0), params)


def render_preview(document: dict[str, Any], pixels: np.ndarray, params: PreviewParams = PreviewParams()) -> Preview:
    """Rig render (left) and panorama reference (right), tone-mapped together into one
    8-bit sRGB picture (:func:`envlight.draw.display_image`, same exposure for both halves)
    with a label on each half. ``pixels``: the ``(H, W, 3)`` linear panorama."""

    pixels = as_radiance(pixels, "panorama")
    hits = cast(params)
    rig = render_rig(document, pixels, params, hits=hits)
    reference = render_reference(pixels, params, hits=hits)
    h, w = rig.shape[:2]
    both = np.zeros((h, 2 * w + params.gap, 3), dtype=np.float32)
    both[:, :w] = rig
    both[:, w + params.gap:] = reference
    image = display_image(both)
    image[:, w:w + params.gap] = 255
    _label(image, "rig", 0)
    _label(image, "panorama", w + params.gap)
    return Preview(rig=rig, reference=reference, image=image)


def _label(image: np.ndarray, text: str, x: int) -> None:
    """Write ``text`` near the top-left corner of a half (in place)."""
    import cv2

    scale = max(image.shape[0] / 720.0, 0.3)
    thickness = max(int(round(2 * scale)), 1)
    origin = (x + int(8 * scale) + 2, int(24 * scale) + 8)
    cv2.putText(image, text, origin, cv2.FONT_HERSHEY_SIMPLEX, scale, (0, 0, 0), thickness + 2, cv2.LINE_AA)
    cv2.putText(image, text, origin, cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), thickness, cv2.LINE_AA)
