"""Fixture generator: panoramas with known lights over a textured background.

Each light is a disc of a given angular radius around a direction, with a blackbody
colour of a known CCT (CIE 1931 2° observer via colour-science, converted to linear sRGB)
and a known radiance. Discs are rendered with 4×4 supersampling per pixel, so a disc's
rendered flux and centroid are exact up to that coverage quadrature; the ground truth
returned is computed from the very pixels rendered.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from envlight.frame import LUMA_REC709, azimuth_elevation_to_direction, pixel_to_direction, row_solid_angles


@dataclass(frozen=True)
class SyntheticLight:
    azimuth_deg: float
    elevation_deg: float
    radius_deg: float
    cct_kelvin: float
    radiance: float  # luminance of the disc, background units

    @property
    def direction(self) -> np.ndarray:
        return azimuth_elevation_to_direction(np.radians(self.azimuth_deg), np.radians(self.elevation_deg))


def blackbody_rgb(kelvin: float) -> np.ndarray:
    """Linear sRGB of a Planckian radiator at ``kelvin``, scaled to luminance 1."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        import colour

        xyz = colour.sd_to_XYZ(colour.sd_blackbody(kelvin))
        rgb = colour.XYZ_to_RGB(xyz, "sRGB", apply_cctf_encoding=False)
    rgb = np.asarray(rgb, dtype=np.float64)
    return rgb / float(rgb @ LUMA_REC709)


def textured_background(height: int, width: int, *, level: float = 0.2, seed: int = 0) -> np.ndarray:
    """A smooth sky-to-ground gradient with low-frequency texture, in [~0.05, ~0.5]."""
    rng = np.random.default_rng(seed)
    v = (np.arange(height) + 0.5)[:, None] / height
    u = (np.arange(width) + 0.5)[None, :] / width
    base = level * (1.5 - v) * (1.0 + 0.3 * np.sin(2 * np.pi * 3 * u) * np.cos(np.pi * 2 * v))
    noise = rng.normal(0.0, 0.05 * level, size=(height, width))
    tint = np.array([0.9, 1.0, 1.15])
    return np.clip((base + noise)[:, :, None] * tint, 0.0, None).astype(np.float32)


def render_lights(
    lights: list[SyntheticLight], height: int = 512, width: int = 1024, *, background: np.ndarray | None = None, supersample: int = 4
) -> tuple[np.ndarray, list[dict[str, np.ndarray]]]:
    """Render ``lights`` into a panorama. Returns the image and, per light, the exact
    rendered ``irradiance`` (Σ L Ω over its pixels, background replaced) and
    ``direction`` (luminance-weighted mean direction of the rendered disc)."""
    image = textured_background(height, width) if background is None else background.copy()
    omega = row_solid_angles(height, width)[:, None]
    offsets = (np.arange(supersample) + 0.5) / supersample - 0.5
    truths = []
    for light in lights:
        centre = light.direction
        cos_r = np.cos(np.radians(light.radius_deg))
        coverage = np.zeros((height, width))
        for dv in offsets:
            for du in offsets:
                dirs = pixel_to_direction(np.arange(width)[None, :] + du, np.arange(height)[:, None] + dv, width, height)
                coverage += (dirs @ centre) >= cos_r
        coverage /= supersample * supersample
        colour = blackbody_rgb(light.cct_kelvin) * light.radiance
        image = (image * (1.0 - coverage[:, :, None]) + coverage[:, :, None] * colour).astype(np.float32)
        weight = coverage * omega
        dirs = pixel_to_direction(np.arange(width)[None, :], np.arange(height)[:, None], width, height)
        mean_dir = np.sum(dirs * weight[:, :, None], axis=(0, 1))
        truths.append(
            {
                "irradiance": colour * np.sum(weight),
                "direction": mean_dir / np.linalg.norm(mean_dir),
                "mask": coverage > 0,
            }
        )
    return image, truths


def sunny_scene(
    height: int = 256, width: int = 512, *, sun_azimuth_deg: float = 30.0, sun_elevation_deg: float = 40.0,
    sun_over_sky: float = 4.0, overcast: bool = False, building: tuple[float, float, float] | None = None,
    ground_albedo: tuple[float, float] = (0.1, 0.3), cloud_cover: float = 0.0, seed: int = 0,
) -> tuple[np.ndarray, dict[str, object]]:
    """An outdoor HDR panorama with a known sun: a clear sky (Perez-like gradient brighter
    towards the horizon, plus the circumsolar aureole ``∝ 1 / (θ² + 1°²)`` around the sun),
    a sun disc of angular radius 0.27° whose irradiance is ``sun_over_sky`` × the sky's
    diffuse horizontal irradiance, and a textured Lambertian ground (albedo 0.1–0.3) lit by
    both. ``overcast``: no sun and no aureole, a uniform bright sky. ``building``: (azimuth
    centre, half width, top elevation) in degrees of a dark block in front of the sky (and
    the sun). ``cloud_cover``: that share of the sky is white cloud (smooth random patches of
    luminance 1.3 × max(the sky's, 1), neutral; none within 6° of the sun, which stays in
    view). Returns ``(image (H, W, 3) float32, truth)`` with the sun's ``direction`` and
    its visible ``irradiance`` (luminance, Σ L Ω of the disc's pixels)."""
    rng = np.random.default_rng(seed)
    dirs = pixel_to_direction(np.arange(width)[None, :], np.arange(height)[:, None], width, height)
    sun = azimuth_elevation_to_direction(np.radians(sun_azimuth_deg), np.radians(sun_elevation_deg))
    el = np.arcsin(np.clip(dirs[..., 1], -1.0, 1.0))
    theta = np.degrees(np.arccos(np.clip(dirs @ sun, -1.0, 1.0)))
    sky = 0.5 + 0.7 * np.exp(-np.maximum(el, 0.0) / 0.25)
    if not overcast:
        sky = sky + 30.0 / (theta**2 + 1.0) + 2.0 * np.exp(-theta / 10.0)
    sky_rgb = sky[:, :, None] * np.array([0.75, 0.9, 1.2]) if not overcast else sky[:, :, None] * np.array([1.0, 1.0, 1.0])
    omega = row_solid_angles(height, width)[:, None]
    up = el > 0.0
    if cloud_cover > 0.0:
        import cv2

        field = cv2.GaussianBlur(rng.normal(size=(height, width)).astype(np.float32), (0, 0), width / 85.0)
        cloud = up & (field > np.quantile(field[up], 1.0 - cloud_cover)) & (theta > 6.0)
        sky_rgb = np.where(cloud[:, :, None], np.maximum(sky_rgb @ LUMA_REC709, 1.0)[:, :, None] * 1.3 * np.array([1.0, 1.0, 1.02]), sky_rgb)
    sky_y = sky_rgb @ LUMA_REC709
    diffuse = float(np.sum(sky_y * omega * np.sin(el) * up))
    image = np.where(up[:, :, None], sky_rgb, 0.0)
    disc = (theta <= max(0.27, 0.75 * 360.0 / width)) & up  # the disc covers at least a pixel or so
    if not overcast and disc.any():
        radiance = sun_over_sky * diffuse / float(np.sum(omega * disc))
        image = np.where(disc[:, :, None], radiance * np.array([1.0, 0.97, 0.92]), image)
    if building is not None:
        centre, half, top = building
        az = np.degrees(np.arctan2(dirs[..., 0], -dirs[..., 2]))
        block = (np.abs((az - centre + 180.0) % 360.0 - 180.0) <= half) & (np.degrees(el) <= top) & up
        image = np.where(block[:, :, None], np.array([0.05, 0.05, 0.06]) * diffuse / np.pi, image)
    sun_e = 0.0 if overcast else float(np.sum((image @ LUMA_REC709) * omega * disc))
    direct = sun_e * max(float(np.sin(np.radians(sun_elevation_deg))), 0.0)
    albedo = ground_albedo[0] + (ground_albedo[1] - ground_albedo[0]) * rng.random((height, width))
    ground = albedo * (direct + diffuse) / np.pi
    image = np.where(up[:, :, None], image, ground[:, :, None] * np.array([1.0, 0.95, 0.85]))
    return image.astype(np.float32), {"direction": sun, "irradiance": sun_e}
