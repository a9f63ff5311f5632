"""Rigs into engines: ``lights.json`` → glTF, three.js, Unity, Blender and ARCore documents.

Pure functions from a rig dict (the ``lights.json`` output contract, frame ``envlight-v1``)
to the target's own document; writing them is :mod:`envlight.io`'s job. Each target has

* one **frame conversion** (``to_<target>``/``from_<target>``): the proper or improper
  rotation taking an envlight-v1 direction to the target's world coordinates, chosen so
  that the same panorama shown by the target's own equirectangular mapping (three.js
  ``EquirectangularReflectionMapping``, Unity ``Skybox/Panoramic``, Blender/Cycles
  Environment Texture) lines up with the exported lights — checked in the tests against
  the targets' own texture-lookup formulas;
* one **exporter** in :data:`EXPORTERS` (``export_rig(rig, target)`` dispatches).

SH coefficients follow a frame change through :func:`sh_transform_matrix`: real order-2
SH bands are invariant under O(3), so coefficients in any orthonormal frame are a 9×9
block-diagonal linear map of the envlight ones, fitted exactly (least squares on sample
directions, residual ~1e-15) rather than hand-written.

Units (see docs/exports.md): a light's ``irradiance`` is ∫ L dω over its region in the
input's linear units × sr. If the panorama's pixels are absolute luminance in cd/m² (nits),
its Rec.709 luminance is the illuminance in **lux** at normal incidence; otherwise multiply
by ``ExportParams.scale`` (your calibration, nits per input unit). Colours are the
irradiance divided by its largest component (linear RGB in [0, 1]); the intensity is
``photometric`` (luminance of the irradiance: lux, as glTF asks) or ``rgb`` (the largest
component, so colour × intensity equals the irradiance exactly, matching the SH ambient in
renderers that add both).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from envlight import __version__
from envlight.ambient import SH_BAND_FACTORS, SH_CONSTANTS, sh_basis
from envlight.errors import InputError, ParameterError, check_choice, check_range
from envlight.evaluate import fibonacci_normals, rig_arrays
from envlight.frame import FRAME, LUMA_REC709
from envlight.rig import round_sig, round_vec

# --------------------------------------------------------------------------- frames

#: 3×3 matrices M with target = M @ envlight (column j = image of envlight axis j).
FRAME_MATRICES: dict[str, np.ndarray] = {
    "gltf": np.eye(3),
    "threejs": np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]]),
    "unity": np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]]),
    "blender": np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]),
    "arcore": np.eye(3),
}


def _apply(matrix: np.ndarray, direction: ArrayLike) -> np.ndarray:
    d = np.asarray(direction, dtype=np.float64)
    return d @ matrix.T


def to_gltf(direction: ArrayLike) -> np.ndarray:
    """envlight-v1 → glTF 2.0 scene coordinates: the identity.

    glTF is y-up, right-handed (spec §3.4, "+Y up, +Z forward" of an asset); envlight-v1 is
    the same axes with the panorama centre along −Z and its right quarter along +X, so the
    glTF scene frame *is* envlight-v1. Domain/range: any ``(..., 3)``.
    """
    return _apply(FRAME_MATRICES["gltf"], direction)


def to_threejs(direction: ArrayLike) -> np.ndarray:
    """envlight-v1 ``(x, y, z)`` → three.js world ``(−z, y, x)`` (a 90° turn about +y).

    three.js ``EquirectangularReflectionMapping`` samples ``u = atan2(d.z, d.x)/2π + 0.5``,
    ``v = asin(d.y)/π + 0.5`` (``equirectUv`` in its shader chunk ``common``), which puts the
    image centre on +X and its right quarter on +Z; this map sends envlight's centre (−Z)
    to +X and its right (+X) to +Z, so lights line up with the same panorama used as
    ``scene.background``. Domain/range: any ``(..., 3)``; determinant +1.
    """
    return _apply(FRAME_MATRICES["threejs"], direction)


def to_unity(direction: ArrayLike) -> np.ndarray:
    """envlight-v1 ``(x, y, z)`` → Unity world ``(−z, y, −x)`` (left-handed, y up).

    Unity's ``Skybox/Panoramic`` shader (latitude-longitude layout, rotation 0) samples
    ``u = 0.5 − atan2(d.z, d.x)/2π``, ``v = 1 − acos(d.y)/π`` (``ToRadialCoords``): image
    centre on +X, right quarter on −Z. This map sends envlight's centre to +X and its right
    to −Z; its determinant is −1, the handedness change. Domain/range: any ``(..., 3)``.
    """
    return _apply(FRAME_MATRICES["unity"], direction)


def to_blender(direction: ArrayLike) -> np.ndarray:
    """envlight-v1 ``(x, y, z)`` → Blender world ``(−z, −x, y)`` (z up, right-handed).

    Cycles/EEVEE's Environment Texture (equirectangular, no Mapping rotation) samples
    ``u = 0.5 − atan2(d.y, d.x)/2π``, ``v = 1 − acos(d.z)/π``
    (Cycles' ``direction_to_equirectangular``, range ``(−2π, π, −π, π)``), i.e. the image
    centre faces **+X** and its right quarter −Y (not −Y for the centre, as often assumed).
    This map sends envlight's centre to +X, its right to −Y and up to +Z: determinant +1.
    The exported script may add a yaw; it then turns lights and world together.
    """
    return _apply(FRAME_MATRICES["blender"], direction)


def to_arcore(direction: ArrayLike) -> np.ndarray:
    """envlight-v1 → ARCore world coordinates: the identity.

    ARCore's world frame is OpenGL-style: y up (gravity aligned), right-handed, the camera
    looking along −Z at session start, and ``getEnvironmentalHdrMainLightDirection`` points
    **toward** the light ([0, 1, 0] = light from straight above), as envlight does. The
    panorama centre is taken as the session's initial −Z. Domain/range: any ``(..., 3)``.
    """
    return _apply(FRAME_MATRICES["arcore"], direction)


FRAME_CONVERSIONS: dict[str, Callable[[ArrayLike], np.ndarray]] = {
    "gltf": to_gltf,
    "threejs": to_threejs,
    "unity": to_unity,
    "blender": to_blender,
    "arcore": to_arcore,
}


def from_target(target: str, direction: ArrayLike) -> np.ndarray:
    """Inverse of ``to_<target>``: target world coordinates → envlight-v1 (``Mᵀ``, M orthogonal)."""
    check_choice("target", target, FRAME_MATRICES)
    return _apply(FRAME_MATRICES[target].T, direction)


# --------------------------------------------------------------------------- SH and rotations


def sh_transform_matrix(matrix: ArrayLike, *, samples: int = 64) -> np.ndarray:
    """9×9 ``S`` with ``Σ_i (S c)_i Y_i(M n) = Σ_i c_i Y_i(n)`` for every unit ``n``.

    ``matrix``: any orthogonal 3×3 ``M`` (rotation or reflection). Coefficients ``c`` of
    order-2 real SH in envlight's basis (three.js order/constants, :func:`sh_basis`)
    become ``S @ c`` in the frame ``M`` maps to. Since each band spans a space invariant
    under O(3) (Ramamoorthi & Hanrahan 2001, §2; Green 2003 "Spherical Harmonic Lighting"
    §rotation), ``B(M n) S = B(n)`` has an exact solution, found by least squares over
    ``samples`` Fibonacci directions (rank 9 needs ≥ 9; 64 gives residual ~1e-15).
    Entries below 1e-12 in magnitude are set to 0.
    """
    m = np.asarray(matrix, dtype=np.float64)
    if m.shape != (3, 3) or not np.allclose(m @ m.T, np.eye(3), atol=1e-9):
        raise ParameterError("matrix must be an orthogonal 3x3 matrix")
    n = fibonacci_normals(samples)
    source = sh_basis(n)
    rotated = sh_basis(n @ m.T)
    s, *_ = np.linalg.lstsq(rotated, source, rcond=None)
    s[np.abs(s) < 1e-12] = 0.0
    return s


def quaternion_z_to(forward: ArrayLike) -> np.ndarray:
    """Unit quaternion ``(x, y, z, w)`` rotating +Z onto unit ``forward``, with no roll.

    ``q = q_y(yaw) ⊗ q_x(pitch)``, ``pitch = asin(−f_y)``, ``yaw = atan2(f_x, f_z)``, i.e.
    ``R = R_y(yaw) R_x(pitch)`` maps (0, 0, 1) to ``f``; the standard (Hamilton, right-hand
    rule on coordinates) rotation ``v' = q v q*``, which is also how Unity's ``Quaternion``
    acts on coordinates. Domain: any non-zero ``(3,)`` (normalised first).
    """
    pitch, yaw = (math.radians(a) for a in yaw_pitch_deg(forward))
    qy = np.array([0.0, math.sin(yaw / 2), 0.0, math.cos(yaw / 2)])
    qx = np.array([math.sin(pitch / 2), 0.0, 0.0, math.cos(pitch / 2)])
    return quaternion_multiply(qy, qx)


def quaternion_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a ⊗ b`` of ``(x, y, z, w)`` quaternions (apply ``b`` first)."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ]
    )


def yaw_pitch_deg(forward: ArrayLike) -> tuple[float, float]:
    """(pitch about x, yaw about y) in degrees of :func:`quaternion_z_to` — Unity's
    ``eulerAngles`` (x, y) with z = 0 for a transform whose ``forward`` is ``forward``."""
    f = np.asarray(forward, dtype=np.float64)
    f = f / np.linalg.norm(f)
    # Straight up/down: yaw is free; take 0 (atan2 of signed zeros would give ±180).
    yaw = math.atan2(f[0], f[2]) if math.hypot(f[0], f[2]) > 1e-12 else 0.0
    return math.degrees(math.asin(max(-1.0, min(1.0, -f[1])))), math.degrees(yaw)


# --------------------------------------------------------------------------- intensities


def _photometric(irradiance: np.ndarray) -> float:
    """Rec.709 luminance of the irradiance (thesis eq 4.1): lux when the input is in nits."""
    return float(LUMA_REC709 @ irradiance)


def _rgb(irradiance: np.ndarray) -> float:
    """The largest component: colour × intensity reproduces the irradiance exactly."""
    return float(np.max(irradiance))


INTENSITY_METHODS: dict[str, Callable[[np.ndarray], float]] = {"photometric": _photometric, "rgb": _rgb}


def colour_intensity(irradiance: ArrayLike, method: str = "photometric", scale: float = 1.0) -> tuple[list[float], float]:
    """(colour, intensity) of a light of linear-RGB ``irradiance`` (input units × sr).

    colour = ``E / max(E)`` (linear RGB in [0, 1], glTF's and every engine's light colour
    range); intensity = ``scale · Y(E)`` (``photometric``, Rec.709 luminance, thesis eq 4.1)
    or ``scale · max(E)`` (``rgb``). Negative or non-finite components count as 0; a black
    light gives colour (1, 1, 1) and intensity 0.
    """
    check_choice("intensity", method, INTENSITY_METHODS)
    e = np.nan_to_num(np.asarray(irradiance, dtype=np.float64), nan=0.0, posinf=0.0, neginf=0.0)
    e = np.maximum(e, 0.0)
    peak = float(np.max(e))
    if peak <= 0.0:
        return [1.0, 1.0, 1.0], 0.0
    colour = [round_sig(c) for c in e / peak]
    return colour, round_sig(scale * INTENSITY_METHODS[method](e))


# --------------------------------------------------------------------------- params


@dataclass(frozen=True)
class ExportParams:
    """Options shared by every exporter.

    ``scale``: multiplies every radiometric value (irradiance, SH) — a calibration to nits,
    or an exposure; > 0. ``intensity``: ``photometric`` | ``rgb`` | ``None`` (the target's
    default: photometric for glTF and Blender, rgb for three.js, Unity and ARCore, whose
    SH ambient must add up with the lights in the same units). ``panorama``: the image
    three.js/Blender load as background (default: the rig's ``input.path``).
    """
    scale: float = 1.0
    intensity: str | None = None
    panorama: str | None = None

    def __post_init__(self) -> None:
        check_range("scale", self.scale, 0.0, open_low=True)
        if self.intensity is not None:
            check_choice("intensity", self.intensity, INTENSITY_METHODS)


# --------------------------------------------------------------------------- rig access


def _check_rig(rig: Any) -> dict[str, Any]:
    if not isinstance(rig, dict) or "lights" not in rig or "ambient" not in rig:
        raise InputError("not an envlight rig: expected a lights.json document with 'lights' and 'ambient'")
    if rig.get("frame", FRAME) != FRAME:
        raise InputError(f"rig frame {rig.get('frame')!r} is not {FRAME!r}")

    if not isinstance(rig["ambient"], dict):
        raise InputError(f"rig ambient must be an object with 'sh'; got {type(rig['ambient']).__name__}")
    ambient = rig["ambient"]
    # every number the exporters read: typed, finite and within ±1e30 (the field named);
    # an ambient without SH exports as zero SH
    rig_arrays({**rig, "ambient": {**ambient, "sh": ambient.get("sh") or [[0.0] * 3] * 9}})
    return rig


def _lights(rig: dict[str, Any]) -> list[dict[str, Any]]:
    return list(rig.get("lights") or [])


def _sh(rig: dict[str, Any]) -> np.ndarray:
    sh = np.asarray(rig["ambient"].get("sh") or np.zeros((9, 3)), dtype=np.float64)
    if sh.shape != (9, 3) or not np.all(np.isfinite(sh)):
        raise InputError("rig ambient.sh must be 9 finite [r, g, b] triples")
    return sh


def _direction(light: dict[str, Any]) -> np.ndarray:
    d = np.asarray(light["direction"], dtype=np.float64)
    norm = float(np.linalg.norm(d))
    if d.shape != (3,) or not math.isfinite(norm) or norm == 0.0:
        raise InputError(f"light direction {light.get('direction')!r} is not a non-zero 3-vector")
    return d / norm


def _key_light(lights: list[dict[str, Any]]) -> dict[str, Any] | None:
    if not lights:
        return None
    return max(lights, key=lambda light: float(LUMA_REC709 @ np.maximum(np.asarray(light["irradiance"], float), 0.0)))


def _input_path(rig: dict[str, Any]) -> str | None:
    """The rig's ``input.path`` as text, or None (absent or not an object)."""
    block = rig.get("input")
    path = block.get("path") if isinstance(block, dict) else None
    return None if path is None else str(path)


def _panorama(rig: dict[str, Any], params: ExportParams) -> str | None:
    return params.panorama or _input_path(rig)


def _provenance(light: dict[str, Any]) -> dict[str, Any]:
    """Where a light's energy came from, for an exporter's free-form fields: its
    ``irradiance_source``, and ``kind`` ("sun"), ``irradiance_range`` and
    ``direction_uncertainty_deg`` when present."""
    record = {"irradiance_source": light.get("irradiance_source", "measured")}
    record.update({key: light[key] for key in ("kind", "irradiance_range", "direction_uncertainty_deg") if key in light})
    return record


def _source(rig: dict[str, Any]) -> dict[str, Any]:
    version = rig.get("envlight_version")
    return {"envlight_version": version if isinstance(version, str) else None, "input": _input_path(rig)}


# --------------------------------------------------------------------------- glTF


def export_gltf(rig: dict[str, Any], params: ExportParams) -> dict[str, Any]:
    """A glTF 2.0 JSON document: one ``KHR_lights_punctual`` directional light per rig light.

    Scene frame = envlight-v1 (:func:`to_gltf`). Each light hangs on a top-level node whose
    ``rotation`` (:func:`quaternion_z_to` of the direction) turns local +Z to the light's
    direction, so the light's local −Z — where a glTF light shines — is ``−direction``.
    ``color`` = irradiance / max, ``intensity`` in lux = luminance × ``scale``
    (:func:`colour_intensity`); each light's ``extras`` say where its energy came from
    (``irradiance_source``, ``kind``, ``irradiance_range``, ``direction_uncertainty_deg``: an estimated sun). The ambient SH (radiance, envlight basis and frame, × scale)
    rides in ``scenes[0].extras.envlight``: glTF has no ratified SH light.
    """
    method = params.intensity or "photometric"
    lights, nodes = [], []
    for index, light in enumerate(_lights(rig)):
        d = to_gltf(_direction(light))
        colour, intensity = colour_intensity(light["irradiance"], method, params.scale)
        lights.append({"name": f"light{index}", "type": "directional", "color": colour, "intensity": intensity, "extras": _provenance(light)})
        nodes.append(
            {
                "name": f"light{index}",
                "rotation": round_vec(quaternion_z_to(d)),
                "extensions": {"KHR_lights_punctual": {"light": index}},
            }
        )
    scene: dict[str, Any] = {
        "name": "envlight rig",
        "extras": {
            "envlight": {
                "frame": f"{FRAME} (= glTF scene axes)",
                "sh_basis": "three.js SphericalHarmonics3 order and constants; radiance coefficients",
                "sh": [round_vec(row * params.scale) for row in _sh(rig)],
                "intensity": method,
                "scale": params.scale,
                "source": _source(rig),
            }
        },
    }
    if nodes:
        scene["nodes"] = list(range(len(nodes)))

    document: dict[str, Any] = {"asset": {"version": "2.0", "generator": f"envlight {__version__}"}, "scene": 0, "scenes": [scene]}
    if nodes:
        document["nodes"] = nodes
        document["extensionsUsed"] = ["KHR_lights_punctual"]
        document["extensions"] = {"KHR_lights_punctual": {"lights": lights}}
    return document


# --------------------------------------------------------------------------- three.js


def export_threejs(rig: dict[str, Any], params: ExportParams) -> dict[str, Any]:
    """JSON for three.js: ``LightProbe`` SH (9 × [r, g, b]) and ``DirectionalLight`` s.

    Frame :func:`to_threejs` (aligned with ``EquirectangularReflectionMapping``); SH rotated
    by :func:`sh_transform_matrix` — three.js's ``SphericalHarmonics3`` uses envlight's basis
    and radiance coefficients (``LightProbeGenerator`` projects radiance; the shader's
    ``shGetIrradianceAt`` applies the cosine lobe), so only the rotation changes. Each light:
    ``position`` = unit direction (three's DirectionalLight shines from position toward its
    target at the origin), colour, intensity (``rgb`` by default: colour × intensity is the
    irradiance, the same units as the probe's).
    """
    method = params.intensity or "rgb"
    s = sh_transform_matrix(FRAME_MATRICES["threejs"])
    sh = s @ _sh(rig) * params.scale
    lights = []
    for index, light in enumerate(_lights(rig)):
        colour, intensity = colour_intensity(light["irradiance"], method, params.scale)
        lights.append(
            {
                "name": f"light{index}",
                "position": round_vec(to_threejs(_direction(light))),
                "color": colour,
                "intensity": intensity,
                "angularRadiusDeg": round_sig(light.get("angular_radius_deg", 0.0)),
            }
        )
    return {
        "format": "envlight-threejs",
        "schema": 1,
        "frame": "three.js world: envlight (x, y, z) -> (-z, y, x); panorama centre on +X, right quarter on +Z",
        "background": {"url": _panorama(rig, params), "mapping": "EquirectangularReflectionMapping"},
        "lightProbe": {"sh": [round_vec(row) for row in sh], "intensity": 1.0},
        "directionalLights": lights,
        "intensity": method,
        "scale": params.scale,
        "source": _source(rig),
    }


# --------------------------------------------------------------------------- Unity

#: Unity SphericalHarmonicsL2 stores, per channel, ``k_i = c_i · K_i · A_l / π`` (the
#: irradiance coefficients pre-multiplied by the basis constant and 1/π) so that
#: ``ShadeSH9(n) = Σ k_i P_i(n)`` with P = (1, y, z, x, xy, yz, 3z²−1, xz, x²−y²) is
#: E(n)/π, the outgoing radiance of a white Lambertian surface.
_K0, _K1, _K2, _K3, _K4 = SH_CONSTANTS
UNITY_SH_FACTORS = np.array([_K0, _K1, _K1, _K1, _K2, _K2, _K3, _K2, _K4]) * SH_BAND_FACTORS / np.pi


def unity_sh(sh: np.ndarray) -> np.ndarray:
    """envlight radiance SH ``(9, 3)`` → Unity ``SphericalHarmonicsL2`` ``(3, 9)`` ``[rgb, i]``.

    Rotated into Unity's frame (:func:`to_unity`, via :func:`sh_transform_matrix`), then
    ``k_i = c_i K_i A_l / π`` (:data:`UNITY_SH_FACTORS`; order L00, L1−1 (y), L10 (z),
    L11 (x), L2−2 (xy), L2−1 (yz), L20 (zz), L21 (xz), L22 (x²−y²), Unity manual "Light
    Probes: technical information"; the pre-multiplication as reconstructed by UnityCG's
    ``SHEvalLinearL0L1``/``SHEvalLinearL2``, e.g. ``unity_SHAr = (k3, k1, k2, k0 − k6)``).
    """
    rotated = sh_transform_matrix(FRAME_MATRICES["unity"]) @ sh
    return (rotated * UNITY_SH_FACTORS[:, None]).T


def export_unity(rig: dict[str, Any], params: ExportParams) -> dict[str, Any]:
    """JSON for Unity: ``SphericalHarmonicsL2`` ``[channel][coefficient]`` and light rotations.

    Frame :func:`to_unity` (left-handed, aligned with ``Skybox/Panoramic`` at rotation 0).
    A Unity directional light shines along its ``transform.forward`` (+Z), so each light
    gets ``forward = −direction`` as ``rotation`` (quaternion x, y, z, w) and
    ``eulerAngles`` (x = pitch, y = yaw, z = 0); colour and intensity ``rgb`` by default.
    """
    method = params.intensity or "rgb"
    lights = []
    for index, light in enumerate(_lights(rig)):
        d = to_unity(_direction(light))
        forward = -d
        pitch, yaw = yaw_pitch_deg(forward)
        colour, intensity = colour_intensity(light["irradiance"], method, params.scale)
        lights.append(
            {
                "name": f"light{index}",
                "direction": round_vec(d),
                "forward": round_vec(forward),
                "rotation": round_vec(quaternion_z_to(forward)),
                "eulerAngles": [round_sig(pitch), round_sig(yaw), 0.0],
                "color": colour,
                "intensity": intensity,
            }
        )
    return {
        "format": "envlight-unity",
        "schema": 1,
        "frame": "Unity world (left-handed, y up): envlight (x, y, z) -> (-z, y, -x); Skybox/Panoramic centre on +X",
        "sphericalHarmonicsL2": [round_vec(row) for row in unity_sh(_sh(rig) * params.scale)],
        "directionalLights": lights,
        "intensity": method,
        "scale": params.scale,
        "source": _source(rig),
    }


# --------------------------------------------------------------------------- ARCore

#: Sign of each envlight (three.js) basis function in ARCore's basis, which carries the
#: Condon–Shortley phase (−1)^m on the m = ±1 functions (y, x, yz, xz). Provenance: ARCore
#: SDK sample ``hello_ar_java`` ``sphericalHarmonicFactors`` = {0.282095, −0.325735,
#: 0.325735, −0.325735, 0.273137, −0.273137, 0.078848, −0.273137, 0.136569}
#: = sign × K_i × A_l / π.
ARCORE_SH_SIGNS = np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0, 1.0, -1.0, 1.0])


def export_arcore(rig: dict[str, Any], params: ExportParams) -> dict[str, Any]:
    """ARCore ``LightEstimate``-style JSON: main light direction + RGB intensity + 27 SH floats.

    Frame :func:`to_arcore`. ``mainLightDirection`` points toward the key light (largest
    luminance of irradiance), like ``getEnvironmentalHdrMainLightDirection``; with no
    light it is ARCore's own default [0, 1, 0] with intensity 0. ``mainLightIntensity``:
    colour × intensity (``rgb`` default: the irradiance × scale). ``ambientSphericalHarmonics``:
    radiance coefficients in ARCore's basis (:data:`ARCORE_SH_SIGNS`), interleaved
    [r0, g0, b0, r1, …] as ``getEnvironmentalHdrAmbientSphericalHarmonics`` returns them.
    """
    method = params.intensity or "rgb"
    key = _key_light(_lights(rig))
    if key is None:
        direction, rgb = [0.0, 1.0, 0.0], [0.0, 0.0, 0.0]
    else:
        direction = round_vec(to_arcore(_direction(key)))
        colour, intensity = colour_intensity(key["irradiance"], method, params.scale)
        rgb = [round_sig(c * intensity) for c in colour]
    sh = (sh_transform_matrix(FRAME_MATRICES["arcore"]) @ _sh(rig)) * ARCORE_SH_SIGNS[:, None] * params.scale
    return {
        "format": "envlight-arcore",
        "schema": 1,
        "frame": "ARCore world (= envlight-v1: y up, right-handed, panorama centre along -Z)",
        "mainLightDirection": direction,
        "mainLightIntensity": rgb,
        "ambientSphericalHarmonics": round_vec(sh.reshape(-1)),
        "intensity": method,
        "scale": params.scale,
        "source": _source(rig),
    }


# --------------------------------------------------------------------------- Blender

BLENDER_TEMPLATE = '''\
"""Generated by envlight {version}: the lighting rig of {source!r} for Blender (>= 2.8).

Run inside Blender:  blender --python THIS_FILE   (or paste into the Text Editor, Run Script).
Frame: envlight (x, y, z) -> Blender (-z, -x, y): z up; the panorama centre faces +X, as
Blender's Environment Texture shows it without rotation. YAW_DEG turns lights and world
together about +Z (90 puts the panorama centre on +Y, the front view's line of sight).
"""
import math

import bpy
from mathutils import Quaternion

PANORAMA = {panorama!r}  # environment texture; edit if the file moved
YAW_DEG = 0.0
# False: the panorama is seen by the camera (and reflections of it by glossy rays), while
# diffuse lighting comes from the sun lamps + the rig's ambient colour (no double counting:
# the rig's ambient excludes the light regions). True: the panorama lights the scene too
# (then hide the suns, which the panorama already contains).
LIGHT_WITH_PANORAMA = False
AMBIENT_RGB = {ambient!r}  # mean ambient radiance (SH L00 x 0.282095) x scale
SUNS = {suns!r}


def sun_lamps():
    yaw = Quaternion((0.0, 0.0, 1.0), math.radians(YAW_DEG))
    made = []
    for sun in SUNS:
        data = bpy.data.lights.new(sun["name"], type="SUN")
        data.energy = sun["strength"]  # W/m^2 (irradiance), = intensity x scale
        data.color = sun["color"]
        data.angle = math.radians(sun["angle_deg"])  # angular diameter
        obj = bpy.data.objects.new(sun["name"], data)
        obj.rotation_mode = "QUATERNION"
        obj.rotation_quaternion = yaw @ Quaternion(sun["rotation_wxyz"])  # local -Z -> shine direction
        bpy.context.scene.collection.objects.link(obj)
        made.append(obj)
    return made


def world():
    scene = bpy.context.scene
    if scene.world is None:
        scene.world = bpy.data.worlds.new("envlight")
    w = scene.world
    w.use_nodes = True
    nodes, links = w.node_tree.nodes, w.node_tree.links
    nodes.clear()
    out = nodes.new("ShaderNodeOutputWorld")
    ambient = nodes.new("ShaderNodeBackground")
    ambient.inputs["Color"].default_value = (*AMBIENT_RGB, 1.0)
    shader = ambient
    try:
        image = bpy.data.images.load(PANORAMA, check_existing=True)
    except RuntimeError:
        print("envlight: panorama not found, world = ambient colour only:", PANORAMA)
        image = None
    if image is not None:
        coords = nodes.new("ShaderNodeTexCoord")
        mapping = nodes.new("ShaderNodeMapping")
        mapping.inputs["Rotation"].default_value[2] = -math.radians(YAW_DEG)
        texture = nodes.new("ShaderNodeTexEnvironment")
        texture.image = image
        texture.projection = "EQUIRECTANGULAR"
        background = nodes.new("ShaderNodeBackground")
        links.new(coords.outputs["Generated"], mapping.inputs["Vector"])
        links.new(mapping.outputs["Vector"], texture.inputs["Vector"])
        links.new(texture.outputs["Color"], background.inputs["Color"])
        if LIGHT_WITH_PANORAMA:
            shader = background
        else:
            path = nodes.new("ShaderNodeLightPath")
            mix = nodes.new("ShaderNodeMixShader")
            links.new(path.outputs["Is Camera Ray"], mix.inputs["Fac"])
            links.new(ambient.outputs["Background"], mix.inputs[1])
            links.new(background.outputs["Background"], mix.inputs[2])
            shader = mix
    links.new(shader.outputs[0], out.inputs["Surface"])
    return w


sun_lamps()
world()
'''


def export_blender(rig: dict[str, Any], params: ExportParams) -> str:
    """A Python script that, run inside Blender, creates sun lamps and an environment world.

    Frame :func:`to_blender`. A sun lamp shines down its local −Z, so its rotation turns
    +Z onto the light's direction (:func:`quaternion_z_to`, written as Blender's
    (w, x, y, z)); ``angle`` (angular diameter) = 2 × ``angular_radius_deg``; ``energy``
    (W/m², irradiance) = intensity (``photometric`` by default) × scale, ``color`` =
    irradiance / max. The world shows the panorama (Environment Texture, unrotated at
    ``YAW_DEG = 0``) and lights with the rig's ambient mean radiance.
    """
    method = params.intensity or "photometric"
    suns = []
    for index, light in enumerate(_lights(rig)):
        d = to_blender(_direction(light))
        x, y, z, w = quaternion_z_to(d)
        colour, intensity = colour_intensity(light["irradiance"], method, params.scale)
        suns.append(
            {
                "name": f"envlight_sun{index}",
                "direction": round_vec(d),
                "rotation_wxyz": round_vec([w, x, y, z]),
                "color": colour,
                "strength": intensity,
                "angle_deg": round_sig(2.0 * float(light.get("angular_radius_deg", 0.0))),
            }
        )
    mean = _sh(rig)[0] * SH_CONSTANTS[0] * params.scale
    ambient = [round_sig(max(0.0, float(c))) for c in mean]
    return BLENDER_TEMPLATE.format(
        version=__version__,
        source=str(_input_path(rig)),
        panorama=str(_panorama(rig, params) or ""),
        ambient=ambient,
        suns=suns,
    )


# --------------------------------------------------------------------------- dispatch


@dataclass(frozen=True)
class Exporter:
    """One target: its document builder and the file suffix it writes."""

    build: Callable[[dict[str, Any], ExportParams], Any]
    suffix: str


EXPORTERS: dict[str, Exporter] = {
    "gltf": Exporter(export_gltf, ".gltf"),
    "threejs": Exporter(export_threejs, ".threejs.json"),
    "unity": Exporter(export_unity, ".unity.json"),
    "blender": Exporter(export_blender, ".blender.py"),
    "arcore": Exporter(export_arcore, ".arcore.json"),
}


def export_rig(rig: dict[str, Any], target: str, params: ExportParams | None = None) -> Any:
    """The ``target`` document (dict for JSON targets, str for the Blender script) of ``rig``.

    ``target`` one of :data:`EXPORTERS`; unknown names raise :class:`ParameterError`
    listing the valid ones; a malformed rig raises :class:`InputError`.
    """
    check_choice("target", target, EXPORTERS)
    return EXPORTERS[target].build(_check_rig(rig), params or ExportParams())


def export_text(rig: dict[str, Any], target: str, params: ExportParams | None = None) -> str:
    """:func:`export_rig` serialised: deterministic JSON, or the script text."""

    document = export_rig(rig, target, params)
    from envlight.io import dumps_json  # here: importing envlight.export loads no image readers

    return document if isinstance(document, str) else dumps_json(document)
