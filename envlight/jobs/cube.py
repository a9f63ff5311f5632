"""One panorama's cube map: read it (the sampling maps computed meanwhile), resample, write.

:class:`CubemapWork` is the unit of ``envlight cubemap`` (one input, or a batch task);
:func:`write_cube_images` also writes ``envlight equirect``'s panoramas.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from envlight import io
from envlight.cubemap import (
    FACES,
    QUALITY_PRESETS,
    CubemapParams,
    cube_to_equirect,
    detect_layout,
    equirect_to_layout,
    equirect_width,
    prepare,
    split,
    to_half,
)
from envlight.errors import ImageShapeError, InputError, ParameterError, check_choice
from envlight.jobs.sphere import canvas_width, read_sphere, sphere_metadata
from envlight.limits import InputLimits
from envlight.transfer import linear_to_srgb

FORMATS = ("exr", "hdr", "png")
#: Default EXR compression of cube maps: PIZ (lossless wavelet + Huffman): the fastest to
#: write of the compact ones at 3–7 % more bytes than ZIP (docs/performance.md). RLE is
#: faster still but 40–70 % larger.
EXR_COMPRESSION = "piz"
#: The file a batch (``--output-dir``) writes per input: OUTDIR/<stem>/cubemap.<format>.
BATCH_NAME = "cubemap"


def output_format(output: str, fmt: str | None) -> str:
    """The format from ``--format`` or else the output's suffix (default exr)."""
    suffix = Path(output).suffix.lower().lstrip(".")
    if fmt is None:
        return suffix if suffix in FORMATS else "exr"
    if suffix in FORMATS and suffix != fmt:
        raise ParameterError(f"--format={fmt} does not match the output name {output!r} (.{suffix})")
    return fmt


def output_paths(output: str, fmt: str, layout: str) -> list[Path]:
    """Files written: ``output`` itself, or ``<stem>_px.<fmt>`` … ``<stem>_nz.<fmt>`` for ``faces``."""
    path = Path(output)
    if path.suffix.lower().lstrip(".") in FORMATS:
        path = path.with_suffix("")
    if layout == "faces":
        return [path.with_name(f"{path.name}_{face}.{fmt}") for face in FACES]
    return [path.with_name(f"{path.name}.{fmt}")]


def write_cube_images(images: list[np.ndarray], paths: list[Path], fmt: str, dtype: str, attributes: dict[str, str], kind: str,
                      compression: str = EXR_COMPRESSION) -> None:
    """Write assembled cube images (or equirect panoramas) as EXR / HDR / PNG (sRGB, only
    for an LDR ``kind`` of input)."""

    if fmt == "png" and kind != "ldr":
        raise ParameterError("--format=png needs an LDR (JPEG/PNG/TIFF) input; use exr or hdr for HDR input")
    for image, path in zip(images, paths):
        if fmt == "exr":
            if dtype == "half" and image.dtype != np.float16:  # an equirect panorama: one float16 copy only
                image = to_half(image)
            io.write_exr(path, image, dtype=dtype, attributes=attributes, compression=compression)
        elif fmt == "hdr":
            io.write_hdr(path, image)
        else:
            io.write_image(path, np.round(linear_to_srgb(image) * 255.0).astype(np.uint8))


def check_face_size(size: int, max_pixels: int) -> None:
    """A cube map's six faces (6·N² texels) count against ``--max-pixels`` like an input."""
    if 6 * size * size > max_pixels:
        raise ParameterError(f"--face-size={size}: six faces of {size}x{size} have {6 * size * size} texels, over --max-pixels={max_pixels}")


def _prepare_quietly(width: int, height: int, params: CubemapParams) -> None:
    """:func:`envlight.cubemap.prepare` for a thread: only a head start (the maps are
    cached), so a failure here is dropped; the main thread's own call then reports it
    (one line, the traceback only with ``-v``) instead of threading's hook printing it."""
    try:
        prepare(width, height, params)
    except BaseException:  # noqa: BLE001 - recomputed, and reported, by the caller
        pass


def read_prepared(path: str, params: CubemapParams, limits: InputLimits = InputLimits()) -> io.Panorama:
    """``io.read_panorama`` (a partial photo sphere placed in its canvas:
    :func:`envlight.jobs.sphere.read_sphere`), with the cube maps for its size computed
    meanwhile in a thread (they depend only on the header's size, or the canvas's; a refused
    size starts no thread, and a file that fails to decode is reported without waiting for it)."""
    width, height = io.read_image_size(path)
    metadata = sphere_metadata(path, limits)
    if metadata.crop is not None:  # the maps are for its canvas
        width = canvas_width(metadata.crop, (height, width), None)
        height = width // 2
    check_face_size(params.resolved_face_size(width), limits.max_pixels)
    worker = None
    if width * height <= limits.max_pixels and (limits.allow_aspect or width == 2 * height):
        worker = threading.Thread(target=_prepare_quietly, args=(width, height, params), daemon=True)
        worker.start()
    panorama, _ = read_sphere(path, limits, metadata)
    # joined only for a panorama that decoded: a 69-byte PNG claiming 16384x8192 is refused
    # at once instead of after seconds and gigabytes of maps for the size its header claims
    # (the daemon thread is abandoned, and ends with the process)
    if worker is not None:
        worker.join()
    return panorama


def cube_to_files(panorama: io.Panorama, params: CubemapParams, output: str, fmt: str, dtype: str, compression: str = EXR_COMPRESSION) -> list[Path]:
    """Resample a loaded panorama and write the cube map; returns the paths written."""
    half = fmt == "exr" and dtype == "half"
    assembled, attributes, _ = equirect_to_layout(panorama.pixels, params, dtype=np.float16 if half else np.float32)
    images = [assembled[name] for name in FACES] if isinstance(assembled, dict) else [assembled]
    paths = output_paths(output, fmt, params.layout)
    attributes = attributes | {"envlight:source_size": f"{panorama.width}x{panorama.height}"}
    write_cube_images(images, paths, fmt, dtype, attributes, panorama.kind, compression)
    return paths


@dataclass(frozen=True)
class CubemapWork:
    """One input of ``envlight cubemap``, picklable (for pools and Dask): as a batch task
    (``work(path, folder)``) it writes ``FOLDER/cubemap.<fmt>`` (``faces``: ``cubemap_px`` …
    ``cubemap_nz``); :meth:`convert` writes any target."""

    params: CubemapParams = field(default_factory=CubemapParams)
    fmt: str = "exr"
    dtype: str = "half"
    compression: str = EXR_COMPRESSION
    limits: InputLimits = field(default_factory=InputLimits)

    @classmethod
    def for_quality(cls, quality: str = "balanced", *, filter: str | None = None, dtype: str | None = None, **fields: Any) -> CubemapWork:
        """The work of a ``--quality`` preset (:data:`envlight.cubemap.QUALITY_PRESETS`);
        ``filter``/``dtype`` given explicitly override it; ``fields``: the CubemapParams
        fields (``face_size``, ``layout``, ``vcross_style``) and this class's others."""

        check_choice("quality", quality, QUALITY_PRESETS)
        preset = QUALITY_PRESETS[quality]
        names = {"face_size", "layout", "vcross_style"}
        params = CubemapParams(filter=filter or preset["filter"], **{k: v for k, v in fields.items() if k in names})
        return cls(params, dtype=dtype or preset["dtype"], **{k: v for k, v in fields.items() if k not in names})

    @property
    def marker(self) -> str:
        """The last file written for an input: its presence means the input is done."""
        return output_paths(BATCH_NAME, self.fmt, self.params.layout)[-1].name

    def convert(self, path: str, target: str) -> list[Path]:
        """Read ``path`` and write its cube map to ``target`` (see :func:`output_paths`)."""
        panorama = read_prepared(path, self.params, self.limits)
        if self.fmt == "png" and panorama.kind != "ldr":
            raise ParameterError(f"{path}: --format=png needs an LDR (JPEG/PNG/TIFF) input; use exr or hdr")
        return cube_to_files(panorama, self.params, target, self.fmt, self.dtype, self.compression)

    def __call__(self, path: str, folder: str) -> tuple[dict[str, Any], tuple[str, ...]]:
        written = [str(w) for w in self.convert(path, str(Path(folder) / BATCH_NAME))]
        return {"input": path, "outputs": written}, tuple(written)


def read_cube(path: str, layout: str, vcross_style: str | None, max_pixels: int) -> tuple[tuple[np.ndarray, ...], str, str]:
    """Read a cube map file (or the six ``<stem>_<face>`` files) → (faces, layout, input kind).

    ``layout='auto'`` takes the EXR's ``envlight:layout`` attribute, else ``faces`` for a
    ``*_px.*`` name, else the image's aspect ratio (4:3 hcross, 3:4 vcross, 6:1 strip).
    """
    source = Path(path)
    attributes: dict[str, Any] = {}
    if source.suffix.lower() == ".exr" and source.exists():
        attributes = io.read_exr_attributes(source)
    style = vcross_style or str(attributes.get("envlight:vcross_style", "rotated"))
    if layout == "auto":
        if "envlight:layout" in attributes:
            layout = str(attributes["envlight:layout"])
        elif source.stem.endswith("_px"):
            layout = "faces"
        else:
            width, height = io.read_image_size(source)
            layout = detect_layout(width, height)
    if layout == "faces":
        if not source.stem.endswith("_px"):
            raise InputError(f"{path}: layout 'faces' needs the +X file, named <stem>_px{source.suffix}")
        stem = source.stem[: -len("_px")]
        panoramas = [io.read_panorama(source.with_name(f"{stem}_{face}{source.suffix}"), allow_aspect=True, max_pixels=max_pixels) for face in FACES]
        faces = tuple(p.pixels for p in panoramas)
        if any(f.shape != faces[0].shape or f.shape[0] != f.shape[1] for f in faces):
            raise ImageShapeError(f"{path}: the six face files must be square and of one size")
        return faces, layout, panoramas[0].kind
    panorama = io.read_panorama(source, allow_aspect=True, max_pixels=max_pixels)
    try:
        faces = split(panorama.pixels, layout, vcross_style=style)
    except ImageShapeError as exc:
        raise ImageShapeError(f"{path}: {exc}") from None
    return faces, layout, panorama.kind


@dataclass(frozen=True)
class EquirectWork:
    """One input of ``envlight equirect``: a cube map (``layout`` "auto" or one of
    :data:`envlight.cubemap.LAYOUTS`) back to a ``width``-column panorama (None: 4 × the face
    size, at most :data:`envlight.limits.MAX_EQUIRECT_WIDTH`), written as ``fmt``."""

    layout: str = "auto"
    vcross_style: str | None = None
    width: int | None = None
    filter: str = "bilinear"
    dtype: str = "float"
    max_pixels: int = InputLimits().max_pixels

    def convert(self, path: str, output: str, fmt: str) -> tuple[Path, str, tuple[int, int]]:
        """Write ``path``'s panorama to ``output`` (its suffix replaced by ``fmt``'s,
        :func:`output_paths`); returns (the file written, the layout read, the panorama's
        (width, height))."""

        faces, used, kind = read_cube(path, self.layout, self.vcross_style, self.max_pixels)
        size = equirect_width(faces[0].shape[0], self.width)
        if size * (size // 2) > self.max_pixels:
            raise ParameterError(f"{path}: a {size}x{size // 2} panorama has {size * (size // 2)} pixels, over --max-pixels={self.max_pixels} (give a smaller --width)")
        pano = cube_to_equirect(faces, size, filter=self.filter)
        written = output_paths(output, fmt, "hcross")[0]  # one image, as a cross layout writes
        attributes = {"envlight:frame": "envlight-v1", "envlight:source_layout": used, "envlight:filter": self.filter}
        write_cube_images([pano], [written], fmt, self.dtype, attributes, kind)
        return written, used, (pano.shape[1], pano.shape[0])
