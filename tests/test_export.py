"""Exports: each target's frame against the target's own texture lookup, SH under frame
changes against each engine's own evaluation formula, glTF through the Khronos validator."""

from __future__ import annotations

import ast
import json
import math
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from envlight import export
from envlight import io as eio
from envlight.ambient import sh_basis, sh_irradiance
from envlight.errors import InputError, ParameterError
from envlight.evaluate import fibonacci_normals
from envlight.frame import azimuth_elevation_to_direction, direction_to_pixel
from tests.clitools import run_cli as _run

TARGETS = ("gltf", "threejs", "unity", "blender", "arcore")
HERE = Path(__file__).resolve().parent

# Known cases in envlight-v1 (issue 2 frame): straight above, panorama centre, its right quarter.
ABOVE, CENTRE, RIGHT = np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, -1.0]), np.array([1.0, 0.0, 0.0])
#: Expected target coordinates of (ABOVE, CENTRE, RIGHT), from each engine's documentation
#: and shader code (see envlight/export.py docstrings): three.js centre +X right +Z; Unity
#: Skybox/Panoramic centre +X right -Z; Blender Environment Texture centre +X right -Y.
KNOWN = {
    "gltf": ([0, 1, 0], [0, 0, -1], [1, 0, 0]),
    "threejs": ([0, 1, 0], [1, 0, 0], [0, 0, 1]),
    "unity": ([0, 1, 0], [1, 0, 0], [0, 0, -1]),
    "blender": ([0, 0, 1], [1, 0, 0], [0, -1, 0]),
    "arcore": ([0, 1, 0], [0, 0, -1], [1, 0, 0]),
}


def _rig(lights=None, sh=None):
    if lights is None:
        lights = [
            {"direction": ABOVE.tolist(), "irradiance": [10.0, 9.0, 8.0], "angular_radius_deg": 0.5},
            {"direction": CENTRE.tolist(), "irradiance": [1.0, 2.0, 3.0], "angular_radius_deg": 2.0},
            {"direction": RIGHT.tolist(), "irradiance": [0.5, 0.5, 0.5], "angular_radius_deg": 4.0},
        ]
    if sh is None:
        sh = np.random.default_rng(3).normal(size=(9, 3)).round(6).tolist()
    return {"schema": 1, "frame": "envlight-v1", "input": {"path": "pano.exr"}, "lights": lights, "ambient": {"mean_luminance": 0.1, "sh": sh}}


def _directions():
    return fibonacci_normals(200)


# --------------------------------------------------------------------------- engines' own lookups
# Written from each engine's shader source, independently of envlight.export's matrices.


def _threejs_uv(t):
    """three.js equirectUv (shader chunk common.glsl.js): u = atan(z, x)/2π + 0.5, v = asin(y)/π + 0.5 (v up)."""
    return np.arctan2(t[..., 2], t[..., 0]) / (2 * np.pi) + 0.5, np.arcsin(np.clip(t[..., 1], -1, 1)) / np.pi + 0.5


def _unity_uv(t):
    """Unity Skybox-Panoramic.shader ToRadialCoords: (0.5, 1) - (atan2(z, x)/2π, acos(y)/π) (v up)."""
    return 0.5 - np.arctan2(t[..., 2], t[..., 0]) / (2 * np.pi), 1.0 - np.arccos(np.clip(t[..., 1], -1, 1)) / np.pi


def _blender_uv(t):
    """Cycles direction_to_equirectangular, range (-2π, π, -π, π): u = (atan2(y, x) - π)/-2π, v = (acos(z) - π)/-π (v up)."""
    return (np.arctan2(t[..., 1], t[..., 0]) - np.pi) / (-2 * np.pi), (np.arccos(np.clip(t[..., 2], -1, 1)) - np.pi) / -np.pi


def _envlight_uv(d):
    """envlight-v1's own (u, v) in [0, 1), v measured upwards like the engines'."""
    u, v = direction_to_pixel(d, 1000, 500)
    return (u + 0.5) / 1000, 1.0 - (v + 0.5) / 500


@pytest.mark.parametrize("target, lookup", [("threejs", _threejs_uv), ("unity", _unity_uv), ("blender", _blender_uv)])
def test_frame_lines_up_with_engine_equirect_lookup(target, lookup):
    d = _directions()
    u_env, v_env = _envlight_uv(d)
    u_tgt, v_tgt = lookup(export.FRAME_CONVERSIONS[target](d))
    du = np.mod(u_tgt - u_env + 0.5, 1.0) - 0.5  # seam-aware
    assert np.max(np.abs(du)) < 1e-9
    np.testing.assert_allclose(v_tgt, v_env, atol=1e-9)


@pytest.mark.parametrize("target", TARGETS)
def test_known_cases_and_round_trip(target):
    convert = export.FRAME_CONVERSIONS[target]
    for source, expected in zip((ABOVE, CENTRE, RIGHT), KNOWN[target]):
        np.testing.assert_allclose(convert(source), expected, atol=1e-12)
    d = _directions()
    np.testing.assert_allclose(export.from_target(target, convert(d)), d, atol=1e-12)
    det = np.linalg.det(export.FRAME_MATRICES[target])
    assert det == pytest.approx(-1.0 if target == "unity" else 1.0)  # Unity alone is left-handed


def test_unknown_target_lists_valid_ones():
    with pytest.raises(ParameterError, match="'arcore', 'blender', 'gltf', 'threejs', 'unity'"):
        export.export_rig(_rig(), "maya")
    with pytest.raises(ParameterError):
        export.from_target("maya", ABOVE)


# --------------------------------------------------------------------------- SH


@pytest.mark.parametrize("target", TARGETS)
def test_sh_transform_preserves_the_function(target):
    m = export.FRAME_MATRICES[target]
    s = export.sh_transform_matrix(m)
    c = np.random.default_rng(1).normal(size=(9, 3))
    n = np.random.default_rng(2).normal(size=(500, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    np.testing.assert_allclose(sh_basis(n @ m.T) @ (s @ c), sh_basis(n) @ c, atol=1e-12)
    # Orthonormal basis + orthogonal frame change: S is orthogonal and block diagonal (to
    # 1e-5 only: the contract's constants 0.315392 and 0.546274 are rounded to 6 digits).
    np.testing.assert_allclose(s @ s.T, np.eye(9), atol=1e-5)
    assert np.all(s[0, 1:] == 0) and np.all(s[1:4, 4:] == 0) and np.all(s[4:, :4] == 0)


def test_sh_transform_of_yaw_rotation_matches_closed_form():
    # Rotation by a about +y maps (x, z) -> (x cos a + z sin a, -x sin a + z cos a); the band-1
    # coefficients of (y, z, x) rotate the same way (vectors): c' = R c on the (x, y, z) part.
    a = 0.7
    r = np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])
    s = export.sh_transform_matrix(r)
    band1 = np.array([3, 1, 2])  # x, y, z coefficient indices
    np.testing.assert_allclose(s[np.ix_(band1, band1)], r, atol=1e-12)
    with pytest.raises(ParameterError):
        export.sh_transform_matrix(np.eye(3) * 2)


def _threejs_irradiance(sh, normal):
    """three.js shGetIrradianceAt (lights_pars_begin.glsl.js), constants verbatim:
    0.886227 = π·0.282095, 2·0.511664 = 2π/3·0.488603, 0.429043·… (R&H 2001 eq 13)."""
    x, y, z = normal[..., 0:1], normal[..., 1:2], normal[..., 2:3]
    r = sh[0] * 0.886227
    r = r + sh[1] * 2.0 * 0.511664 * y + sh[2] * 2.0 * 0.511664 * z + sh[3] * 2.0 * 0.511664 * x
    r = r + sh[4] * 2.0 * 0.429043 * x * y + sh[5] * 2.0 * 0.429043 * y * z
    r = r + sh[6] * (0.743125 * z * z - 0.247708) + sh[7] * 2.0 * 0.429043 * x * z
    return r + sh[8] * 0.429043 * (x * x - y * y)


def test_threejs_probe_gives_the_rig_irradiance_in_three_world():
    rig = _rig()
    doc = export.export_rig(rig, "threejs")
    sh3 = np.asarray(doc["lightProbe"]["sh"])
    n = _directions()
    expected = sh_irradiance(np.asarray(rig["ambient"]["sh"]), n)
    got = _threejs_irradiance(sh3, export.to_threejs(n))
    np.testing.assert_allclose(got, expected, rtol=2e-5, atol=2e-5)  # three.js's 6-digit constants


def test_unity_sh_reconstructs_irradiance_over_pi_with_shadesh9():
    rig = _rig()
    sh = np.asarray(export.export_rig(rig, "unity")["sphericalHarmonicsL2"])
    assert sh.shape == (3, 9)
    n = _directions()
    u = export.to_unity(n)
    x, y, z = u[:, 0], u[:, 1], u[:, 2]
    out = []
    for k in sh:  # UnityCG SHEvalLinearL0L1 + SHEvalLinearL2 from unity_SHAr/SHBr/SHC
    # unity_SHAr = (k3, k1, k2, k0 - k6), unity_SHBr = (k4, k5, 3 k6, k7), unity_SHC = k8
        a = k[3] * x + k[1] * y + k[2] * z + (k[0] - k[6])
        b = k[4] * x * y + k[5] * y * z + 3 * k[6] * z * z + k[7] * x * z
        out.append(a + b + k[8] * (x * x - y * y))
    expected = sh_irradiance(np.asarray(rig["ambient"]["sh"]), n) / np.pi
    np.testing.assert_allclose(np.stack(out, axis=1), expected, rtol=1e-6, atol=1e-6)


def test_arcore_sh_with_sample_factors_gives_irradiance_over_pi():
    rig = _rig()
    doc = export.export_rig(rig, "arcore")
    c = np.asarray(doc["ambientSphericalHarmonics"]).reshape(9, 3)  # interleaved r, g, b
    # hello_ar_java sphericalHarmonicFactors and environmental_hdr.frag's polynomial.
    f = np.array([0.282095, -0.325735, 0.325735, -0.325735, 0.273137, -0.273137, 0.078848, -0.273137, 0.136569])
    n = _directions()
    x, y, z = (n[:, i : i + 1] for i in range(3))
    k = c * f[:, None]
    got = k[0] + k[1] * y + k[2] * z + k[3] * x + k[4] * x * y + k[5] * y * z + k[6] * (3 * z * z - 1) + k[7] * x * z + k[8] * (x * x - y * y)
    expected = sh_irradiance(np.asarray(rig["ambient"]["sh"]), n) / np.pi
    np.testing.assert_allclose(got, expected, rtol=2e-5, atol=2e-5)
    assert doc["mainLightDirection"] == [0.0, 1.0, 0.0]  # the brightest (luminance) light: above
    np.testing.assert_allclose(doc["mainLightIntensity"], [10.0, 9.0, 8.0])


def test_arcore_without_lights_uses_arcore_default():
    doc = export.export_rig(_rig(lights=[]), "arcore")
    assert doc["mainLightDirection"] == [0.0, 1.0, 0.0] and doc["mainLightIntensity"] == [0.0, 0.0, 0.0]


# --------------------------------------------------------------------------- rotations


def _quat_matrix(q):
    """Rotation matrix of unit quaternion (x, y, z, w), textbook (Shoemake 1985)."""
    x, y, z, w = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


@settings(max_examples=60, deadline=None)
@given(st.floats(-math.pi, math.pi), st.floats(-math.pi / 2, math.pi / 2))
def test_quaternion_turns_z_onto_any_direction(azimuth, elevation):
    f = azimuth_elevation_to_direction(azimuth, elevation)
    q = export.quaternion_z_to(f)
    assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(_quat_matrix(q) @ [0, 0, 1], f, atol=1e-9)


def test_gltf_nodes_shine_along_minus_direction():
    rig = _rig()
    doc = export.export_rig(rig, "gltf")
    lights = doc["extensions"]["KHR_lights_punctual"]["lights"]
    assert doc["extensionsUsed"] == ["KHR_lights_punctual"] and doc["scenes"][0]["nodes"] == [0, 1, 2]
    for node, light, source in zip(doc["nodes"], lights, rig["lights"]):
        shine = _quat_matrix(node["rotation"]) @ [0, 0, -1]  # a glTF light shines down local -Z
        np.testing.assert_allclose(shine, -np.asarray(source["direction"]), atol=1e-6)
        assert light["type"] == "directional" and max(light["color"]) == 1.0
        e = np.asarray(source["irradiance"])
        assert light["intensity"] == pytest.approx(0.2126 * e[0] + 0.7152 * e[1] + 0.0722 * e[2], rel=1e-6)
        np.testing.assert_allclose(light["color"], e / e.max(), rtol=1e-6)
    # The light at the panorama centre (direction -Z) shines along +Z: a half turn about y.
    np.testing.assert_allclose(np.abs(doc["nodes"][1]["rotation"]), [0, 1, 0, 0], atol=1e-9)


def test_unity_rotation_and_euler_angles_agree():
    doc = export.export_rig(_rig(), "unity")
    above, centre, right = doc["directionalLights"]
    assert above["eulerAngles"] == [90.0, 0.0, 0.0]  # Unity's classic sun straight down
    np.testing.assert_allclose(centre["forward"], [-1, 0, 0], atol=1e-12)  # shines from +X (image centre)
    np.testing.assert_allclose(right["forward"], [0, 0, 1], atol=1e-12)
    for light in doc["directionalLights"]:
        pitch, yaw, _ = np.radians(light["eulerAngles"])
        # Unity applies eulerAngles z, then x, then y (world axes): forward = Ry Rx (0, 0, 1).
        forward = [math.cos(pitch) * math.sin(yaw), -math.sin(pitch), math.cos(pitch) * math.cos(yaw)]
        np.testing.assert_allclose(forward, light["forward"], atol=1e-6)
        np.testing.assert_allclose(_quat_matrix(light["rotation"]) @ [0, 0, 1], light["forward"], atol=1e-6)


def test_threejs_light_positions_and_rgb_intensity():
    doc = export.export_rig(_rig(), "threejs", export.ExportParams(scale=2.0))
    positions = [light["position"] for light in doc["directionalLights"]]
    np.testing.assert_allclose(positions, KNOWN["threejs"], atol=1e-12)
    first = doc["directionalLights"][0]
    np.testing.assert_allclose(np.asarray(first["color"]) * first["intensity"], [20.0, 18.0, 16.0], rtol=1e-6)
    assert doc["background"]["url"] == "pano.exr"


# --------------------------------------------------------------------------- Blender


def _blender_suns(script):
    tree = ast.parse(script)
    for node in tree.body:
        if isinstance(node, ast.Assign) and getattr(node.targets[0], "id", None) == "SUNS":
            return ast.literal_eval(node.value)
    raise AssertionError("no SUNS in script")


def test_blender_script_compiles_and_suns_point_right():
    rig = _rig()
    script = export.export_rig(rig, "blender", export.ExportParams(panorama="/data/pano.exr"))
    compile(script, "lights.blender.py", "exec")
    assert "PANORAMA = '/data/pano.exr'" in script
    suns = _blender_suns(script)
    for sun, source, expected in zip(suns, rig["lights"], KNOWN["blender"]):
        w, x, y, z = sun["rotation_wxyz"]
        shine = _quat_matrix([x, y, z, w]) @ [0, 0, -1]  # a Blender sun shines down local -Z
        np.testing.assert_allclose(shine, -np.asarray(expected, float), atol=1e-6)
        assert sun["angle_deg"] == pytest.approx(2 * source["angular_radius_deg"])


BLENDER_PROBE = """
import bpy
from mathutils import Vector
for o in [o for o in bpy.data.objects if o.type == "MESH"]:
    bpy.data.objects.remove(o)  # the factory cube would hide the world
bpy.context.view_layer.update()
for o in bpy.data.objects:
    if o.name.startswith("envlight_sun"):
        print("SHINE", o.name, *(o.matrix_world.to_quaternion() @ Vector((0, 0, -1))))
scene = bpy.context.scene
scene.render.engine = "CYCLES"
scene.cycles.samples = 1
scene.cycles.use_denoising = False
scene.render.resolution_x = scene.render.resolution_y = 4
cam = bpy.data.objects.new("cam", bpy.data.cameras.new("cam"))
scene.collection.objects.link(cam)
scene.camera = cam
cam.data.angle = 0.2
cam.rotation_mode = "QUATERNION"
for name, direction in (("plus_x", (1, 0, 0)), ("minus_y", (0, -1, 0))):
    cam.rotation_quaternion = Vector(direction).to_track_quat("-Z", "Y")
    scene.render.filepath = OUT + "/" + name + ".png"
    bpy.ops.render.render(write_still=True)
    print("VIEW", name, *list(bpy.data.images.load(scene.render.filepath).pixels)[:3])
"""


@pytest.mark.skipif(shutil.which("blender") is None, reason="Blender not installed")
def test_blender_script_runs_in_blender_and_lines_up(tmp_path):
    """Run the script in Blender (Cycles), then look through a camera along +X and -Y:
    they must see the panorama's centre and right quarter; suns must shine along -direction."""
    from envlight.frame import column_azimuths

    az = np.degrees(column_azimuths(64))
    pano = np.zeros((32, 64, 3), np.uint8)
    pano[:, np.abs(az) < 45] = [255, 0, 0]  # centre: red
    pano[:, (az >= 45) & (az < 135)] = [0, 255, 0]  # right quarter: green
    pano[:, np.abs(az) >= 135] = [0, 0, 255]  # back (and left) : blue
    pano[:, (az <= -45) & (az > -135)] = [0, 0, 255]
    eio.write_image(tmp_path / "pano.png", pano)
    rig = _rig()
    rig["lights"].append({"direction": [0.6, 0.0, -0.8], "irradiance": [1.0, 1.0, 1.0], "angular_radius_deg": 1.0})
    script = export.export_rig(rig, "blender", export.ExportParams(panorama=str(tmp_path / "pano.png")))
    path = tmp_path / "rig.py"
    path.write_text(script + f"\nOUT = {str(tmp_path)!r}\n" + BLENDER_PROBE)
    out = subprocess.run(["blender", "-b", "--factory-startup", "--python-exit-code", "1", "--python", str(path)], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    shine = {f[1]: np.array(f[2:], float) for f in (line.split() for line in out.stdout.splitlines()) if f and f[0] == "SHINE"}
    assert sorted(shine) == [f"envlight_sun{i}" for i in range(4)]
    for i, light in enumerate(rig["lights"]):
        np.testing.assert_allclose(shine[f"envlight_sun{i}"], -export.to_blender(light["direction"]), atol=1e-5)
    view = {f[1]: np.array(f[2:], float) for f in (line.split() for line in out.stdout.splitlines()) if f and f[0] == "VIEW"}
    assert np.argmax(view["plus_x"]) == 0 and view["plus_x"][0] > 0.5  # +X sees the centre (red)
    assert np.argmax(view["minus_y"]) == 1 and view["minus_y"][1] > 0.5  # -Y sees the right quarter (green)


# --------------------------------------------------------------------------- robustness


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf, -1.0, 0.0, 1.0])
def test_colour_intensity_never_crashes(value):
    colour, intensity = export.colour_intensity([value, 0.5, 0.0])
    assert all(0.0 <= c <= 1.0 for c in colour) and math.isfinite(intensity) and intensity >= 0.0
    assert export.colour_intensity([0.0, 0.0, 0.0]) == ([1.0, 1.0, 1.0], 0.0)


@pytest.mark.parametrize("target", TARGETS)
def test_every_target_handles_empty_and_rejects_bad_rigs(target):
    export.export_text(_rig(lights=[], sh=[[0, 0, 0]] * 9), target)
    with pytest.raises(InputError):
        export.export_rig({"lights": []}, target)
    with pytest.raises(InputError):
        export.export_rig(_rig(sh=[[math.nan, 0, 0]] * 9), target)
    with pytest.raises(InputError):
        export.export_rig(_rig(lights=[{"direction": [0, 0, 0], "irradiance": [1, 1, 1]}]), target)
    with pytest.raises(InputError, match="ambient"):  # was an AttributeError (exit 4) past a faked ambient
        export.export_rig({"lights": [], "ambient": []}, target)
    with pytest.raises(ParameterError):
        export.ExportParams(scale=0.0)


def test_exports_are_deterministic():
    for target in TARGETS:
        assert export.export_text(_rig(), target) == export.export_text(_rig(), target)


# --------------------------------------------------------------------------- CLI


def test_cli_export_writes_each_target(tmp_path, capsys):
    rig_path = tmp_path / "lights.json"
    rig_path.write_text(json.dumps(_rig()))
    for target in TARGETS:
        code, _, err = _run(["export", str(rig_path), "--to", target], capsys)
        assert code == 0, err
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["lights.arcore.json", "lights.blender.py", "lights.gltf", "lights.json", "lights.threejs.json", "lights.unity.json"]
    code, out, _ = _run(["export", str(rig_path), "--to", "arcore", "-o", "-"], capsys)
    assert code == 0 and len(json.loads(out)["ambientSphericalHarmonics"]) == 27
    code, _, err = _run(["export", str(rig_path), "--to", "maya"], capsys)
    assert code == 2
    (tmp_path / "bad.json").write_text("{")
    code, _, err = _run(["export", str(tmp_path / "bad.json"), "--to", "gltf"], capsys)
    assert code == 1 and "bad.json" in err


# --------------------------------------------------------------------------- Khronos validator


#: npm packages the tests run when node is present (pinned: the versions checked here).
NPM_PACKAGES = {"gltf-validator": "2.0.0-dev.3.10", "three": "0.187.0"}


def _npm_dir(package: str) -> Path | None:
    """A folder with node_modules/<package>: $ENVLIGHT_NODE_MODULES, or a per-user cache
    filled once by npm (the npm registry is the tools' ordinary source); None without node."""
    if shutil.which("node") is None:
        return None
    folder = Path(os.environ.get("ENVLIGHT_NODE_MODULES") or Path.home() / ".cache" / "envlight-node")
    if (folder / "node_modules" / package).is_dir():
        return folder
    if shutil.which("npm") is None:
        return None
    folder.mkdir(parents=True, exist_ok=True)
    spec = f"{package}@{NPM_PACKAGES[package]}"
    try:
        subprocess.run(["npm", "install", "--prefix", str(folder), "--no-audit", "--no-fund", spec], capture_output=True, timeout=300, check=True)
    except (subprocess.SubprocessError, OSError):
        return None
    return folder if (folder / "node_modules" / package).is_dir() else None


@pytest.fixture(scope="module")
def gltf_validator():
    folder = _npm_dir("gltf-validator")
    if folder is None:
        pytest.skip("node or the npm gltf-validator package is not available")
    return folder


@pytest.fixture(scope="module")
def threejs():
    folder = _npm_dir("three")
    if folder is None:
        pytest.skip("node or the npm three package is not available")
    return folder


def test_threejs_own_code_evaluates_probe_to_rig_irradiance(threejs):
    rig = _rig()
    doc = export.export_rig(rig, "threejs")
    n = _directions()[:50]
    payload = json.dumps({"sh": doc["lightProbe"]["sh"], "normals": export.to_threejs(n).tolist()})
    out = subprocess.run(["node", str(HERE / "threejs_sh.mjs"), str(threejs)], input=payload, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    got = np.asarray(json.loads(out.stdout)["irradiance"])
    expected = sh_irradiance(np.asarray(rig["ambient"]["sh"]), n)
    np.testing.assert_allclose(got, expected, rtol=2e-5, atol=2e-5)  # three.js's 6-digit constants


def test_gltf_passes_khronos_validator(tmp_path, gltf_validator, corpus):
    from envlight.io import Panorama
    from envlight.jobs import DetectJob, detect_panorama

    files = []
    for name, rig in (("synthetic", _rig()), ("empty", _rig(lights=[]))):
        files.append(tmp_path / f"{name}.gltf")
        files[-1].write_text(export.export_text(rig, "gltf"))
    for name in ("sunrise", "interior"):
        pano = Panorama.from_array(corpus[name], path=f"{name}.exr")
        _, _, document = detect_panorama(pano, DetectJob(analysis_width=512))
        files.append(tmp_path / f"{name}.gltf")
        files[-1].write_text(export.export_text(document, "gltf"))
    out = subprocess.run(["node", str(HERE / "gltf_validate.cjs"), str(gltf_validator), *map(str, files)], capture_output=True, text=True, timeout=120)
    reports = [json.loads(line) for line in out.stdout.splitlines()]
    assert len(reports) == len(files), out.stderr
    for report in reports:
        assert report["numErrors"] == 0, report["messages"]
        assert report["numWarnings"] == 0, report["messages"]
