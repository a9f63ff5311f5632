"""``envlight cubemap``: a panorama as a cube map (cross, strip or six faces)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import click

from envlight.cli.options import batch_options, finish, info, input_options, run_many
from envlight.limits import MAX_FACE_SIZE

FORMATS = ("exr", "hdr", "png")
#: Default EXR compression of cube maps: PIZ (lossless wavelet + Huffman). On the quiet
#: 2-core machine, for an 8K → 2048-face half hcross, it wrote in 0.75–0.80 s against ZIP
#: 0.99–1.10 s and ZIPS 1.28–1.46 s at 3–7 % more bytes than ZIP (both from an 8-bit JPEG
#: and from an HDR EXR; docs/performance.md). RLE is faster still but 40–70 % larger.
EXR_COMPRESSION = "piz"
COMPRESSIONS = ("none", "rle", "zips", "zip", "piz")


def output_format(output: str, fmt: str | None) -> str:
    """The format from ``--format`` or else the output's suffix (default exr)."""
    from envlight.errors import ParameterError

    suffix = Path(output).suffix.lower().lstrip(".")
    if fmt is None:
        return suffix if suffix in FORMATS else "exr"
    if suffix in FORMATS and suffix != fmt:
        raise ParameterError(f"--format={fmt} does not match the output name {output!r} (.{suffix})")
    return fmt


def output_paths(output: str, fmt: str, layout: str) -> list[Path]:
    """Files written: ``output`` itself, or ``<stem>_px.<fmt>`` … ``<stem>_nz.<fmt>`` for ``faces``."""
    from envlight.cubemap import FACES

    path = Path(output)
    if path.suffix.lower().lstrip(".") in FORMATS:
        path = path.with_suffix("")
    if layout == "faces":
        return [path.with_name(f"{path.name}_{face}.{fmt}") for face in FACES]
    return [path.with_name(f"{path.name}.{fmt}")]


def write_cube_images(images: list[Any], paths: list[Path], fmt: str, dtype: str, attributes: dict[str, str], kind: str, compression: str = EXR_COMPRESSION) -> None:
    """Write assembled cube images (or equirect panoramas) as EXR / HDR / PNG."""
    import numpy as np

    from envlight import io
    from envlight.errors import ParameterError
    from envlight.transfer import linear_to_srgb

    if fmt == "png" and kind != "ldr":
        raise ParameterError("--format=png needs an LDR (JPEG/PNG/TIFF) input; use exr or hdr for HDR input")
    from envlight.cubemap import to_half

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
    from envlight.errors import ParameterError

    if 6 * size * size > max_pixels:
        raise ParameterError(f"--face-size={size}: six faces of {size}x{size} have {6 * size * size} texels, over --max-pixels={max_pixels}")


def _prepare_quietly(width: int, height: int, params: Any) -> None:
    """:func:`envlight.cubemap.prepare` for a thread: only a head start (the maps are
    cached), so a failure here is dropped; the main thread's own call then reports it
    (one line, the traceback only with ``-v``) instead of threading's hook printing it."""
    from envlight.cubemap import prepare

    try:
        prepare(width, height, params)
    except BaseException:  # noqa: BLE001 - recomputed, and reported, by the caller
        pass


def read_prepared(path: str, params: Any, *, allow_aspect: bool, max_pixels: int) -> Any:
    """``io.read_panorama``, with the cube maps for its size computed meanwhile in a thread
    (they depend only on the header's size; a refused size starts no thread, and a file
    that fails to decode is reported without waiting for it)."""
    import threading

    from envlight import io

    width, height = io.read_image_size(path)
    check_face_size(params.resolved_face_size(width), max_pixels)
    worker = None
    if width * height <= max_pixels and (allow_aspect or width == 2 * height):
        worker = threading.Thread(target=_prepare_quietly, args=(width, height, params), daemon=True)
        worker.start()
    panorama = io.read_panorama(path, allow_aspect=allow_aspect, max_pixels=max_pixels)
    # joined only for a panorama that decoded: a 69-byte PNG claiming 16384x8192 is refused
    # at once instead of after 4.7 s and 1.5 GB of maps for the size its header claims
    # (the daemon thread is abandoned, and ends with the process)
    if worker is not None:
        worker.join()
    return panorama


def cube_to_files(panorama: Any, params: Any, output: str, fmt: str, dtype: str, compression: str = EXR_COMPRESSION) -> list[Path]:
    """Resample a loaded panorama and write the cube map; returns the paths written."""
    import numpy as np

    from envlight.cubemap import FACES, equirect_to_layout

    kind = panorama.kind
    half = fmt == "exr" and dtype == "half"
    assembled, attributes, _ = equirect_to_layout(panorama.pixels, params, dtype=np.float16 if half else np.float32)
    images = [assembled[name] for name in FACES] if isinstance(assembled, dict) else [assembled]
    paths = output_paths(output, fmt, params.layout)
    attributes = attributes | {"envlight:source_size": f"{panorama.width}x{panorama.height}"}
    write_cube_images(images, paths, fmt, dtype, attributes, kind, compression)
    return paths


#: The file a batch (``--output-dir``) writes per input: OUTDIR/<stem>/cubemap.<format>.
BATCH_NAME = "cubemap"


@dataclass(frozen=True)
class CubemapWork:
    """One input of ``envlight cubemap``, picklable (for pools and Dask): as a batch task
    (``work(path, folder)``) it writes ``FOLDER/cubemap.<fmt>`` (``faces``: ``cubemap_px`` …
    ``cubemap_nz``); :meth:`convert` writes any target."""

    params: Any  # envlight.cubemap.CubemapParams
    fmt: str = "exr"
    dtype: str = "half"
    compression: str = EXR_COMPRESSION
    allow_aspect: bool = False
    max_pixels: int | None = None

    @property
    def marker(self) -> str:
        """The last file written for an input: its presence means the input is done."""
        return output_paths(BATCH_NAME, self.fmt, self.params.layout)[-1].name

    def convert(self, path: str, target: str) -> list[Path]:
        """Read ``path`` and write its cube map to ``target`` (see :func:`output_paths`)."""
        from envlight import io
        from envlight.errors import ParameterError

        panorama = read_prepared(path, self.params, allow_aspect=self.allow_aspect, max_pixels=self.max_pixels or io.DEFAULT_MAX_PIXELS)
        if self.fmt == "png" and panorama.kind != "ldr":
            raise ParameterError(f"{path}: --format=png needs an LDR (JPEG/PNG/TIFF) input; use exr or hdr")
        return cube_to_files(panorama, self.params, target, self.fmt, self.dtype, self.compression)

    def __call__(self, path: str, folder: str) -> tuple[dict[str, Any], tuple[str, ...]]:
        written = [str(w) for w in self.convert(path, str(Path(folder) / BATCH_NAME))]
        return {"input": path, "outputs": written}, tuple(written)


@click.command()
@click.argument("panoramas", nargs=-1, required=True, type=click.Path())
@click.option("-o", "--output", type=click.Path(dir_okay=False), help="Output file (one input), e.g. cube.exr; 'faces' writes <stem>_px … <stem>_nz. [default: <input stem>_cube.<format> in the current folder]")
@click.option("--output-dir", type=click.Path(), help="Batch mode: PANORAMAS may be folders; each input gets OUTDIR/<stem>/cubemap.<format>, with -j, --summary, --skip-existing, --dask (docs/batch.md).")
@click.option("--layout", type=click.Choice(["hcross", "vcross", "faces", "strip"]), default="hcross", show_default=True, help="hcross 4N x 3N, vcross 3N x 4N, strip 6N x N (+X -X +Y -Y +Z -Z), or six files.")
@click.option("--face-size", type=click.IntRange(1, MAX_FACE_SIZE), help=f"Face edge N in texels, at most {MAX_FACE_SIZE}; the six faces' 6·N² texels count against --max-pixels. [default: panorama width / 4, at most {MAX_FACE_SIZE}]")
@click.option("--quality", type=click.Choice(["fast", "balanced", "best"]), default="balanced", show_default=True, help="Preset (docs/accuracy.md): fast = bilinear, half; balanced = area, half; best = area, float. --filter/--dtype override it.")
@click.option("--filter", "filter_", type=click.Choice(["area", "bilinear", "nearest"]), help="area: average over each texel's footprint (no aliasing); bilinear/nearest: point samples. [default: from --quality, area]")
@click.option("--dtype", type=click.Choice(["half", "float"]), help="EXR sample type. [default: from --quality, half]")
@click.option("--compression", type=click.Choice(COMPRESSIONS), default=EXR_COMPRESSION, show_default=True, help="EXR compression (all lossless).")
@click.option("--format", "fmt", type=click.Choice(FORMATS), help="exr, hdr (Radiance RGBE) or png (LDR input only, sRGB). [default: from -o, else exr]")
@click.option("--vcross-style", type=click.Choice(["rotated", "unrotated"]), default="rotated", show_default=True, help="vcross -Z cell: rotated 180° (Filament/cmft/CubeMapGen) or as is (Unity/DirectXTex).")
@input_options
@batch_options
@click.pass_context
def command(ctx: click.Context, panoramas: tuple[str, ...], output: str | None, output_dir: str | None, layout: str, face_size: int | None, quality: str, filter_: str | None, dtype: str | None, compression: str, fmt: str | None, vcross_style: str, allow_aspect: bool, max_pixels: int, **batch: Any) -> None:
    """Convert each equirectangular PANORAMA to a cube map (OpenGL/KTX faces; +Z = panorama centre).

    The EXR header records layout, face order, frame and filter (envlight:* attributes).
    Conventions and a labelled picture: docs/cubemap.md.
    """
    from envlight.cubemap import QUALITY_PRESETS, CubemapParams
    from envlight.errors import ParameterError

    preset = QUALITY_PRESETS[quality]
    filter_, dtype = filter_ or preset["filter"], dtype or preset["dtype"]
    if output is not None and len(panoramas) > 1:
        raise click.BadParameter("-o names one file; give one PANORAMA with -o, or several without (or --output-dir)", param_hint="-o")
    if output is not None and output_dir is not None:
        raise click.BadParameter("give -o FILE (one input) or --output-dir DIR (a batch), not both", param_hint="--output-dir")
    try:
        params = CubemapParams(face_size=face_size, filter=filter_, layout=layout, vcross_style=vcross_style)
        formats = {path: output_format(output or f"{Path(path).stem}_cube", fmt) for path in panoramas}
    except ParameterError as exc:
        raise click.BadParameter(str(exc)) from None
    job = CubemapWork(params, fmt or "exr", dtype, compression, allow_aspect, max_pixels)
    if output_dir is not None:
        finish(batch_cubemaps(ctx, panoramas, output_dir, job, batch))
        return
    used = [f"--{name.replace('_', '-')}" for name in ("jobs", "summary", "skip_existing", "dask", "pattern", "recursive")
            if batch.get(name) not in (None, False, 1)]
    if used:
        raise click.BadParameter(f"{', '.join(used)}: only with --output-dir DIR (batch mode)", param_hint="--output-dir")

    def work(path: str) -> None:
        written = dataclasses.replace(job, fmt=formats[path]).convert(path, output or f"{Path(path).stem}_cube")
        info(ctx, f"{path}: {params.layout} cube map -> {', '.join(map(str, written))}")

    finish(run_many(ctx, panoramas, work))


def batch_cubemaps(ctx: click.Context, panoramas: tuple[str, ...], output_dir: str, work: CubemapWork, options: dict[str, Any]) -> int:
    """Cube maps for files and folders into OUTDIR/<stem>/ through the batch driver."""
    from envlight.batch import discover
    from envlight.cli.batching import drive
    from envlight.errors import InputError
    from envlight.io import check_output_dir

    check_output_dir(output_dir, panoramas)
    tasks = discover(panoramas, output_dir, pattern=options["pattern"], recursive=options["recursive"])
    if not tasks:
        raise InputError(f"no image files in {', '.join(panoramas)}" + (f" matching {options['pattern']!r}" if options["pattern"] else ""))

    def note(rec: dict[str, Any]) -> str:
        skipped = " (exists, skipped)" if rec["status"] == "skipped" else ""
        return f"{rec['path']}: {work.params.layout} cube map -> {rec['output']}{skipped}"

    _, code = drive(ctx, tasks, work, jobs=options["jobs"], dask=options["dask"], skip_existing=options["skip_existing"],
                    summary=options["summary"], label="cubemap: ", on_record=note)
    return code


def cubemap_stage(params: Any = None, *, dtype: str = "half", allow_aspect: bool = False, max_pixels: int | None = None) -> Any:
    """The cube map stage of ``envlight run``: ``OUTDIR/<stem>/cubemap.exr`` (hcross by default)."""
    from envlight import io
    from envlight.cubemap import CubemapParams
    from envlight.jobs import StageRun

    params = params or CubemapParams()
    limit = max_pixels or io.DEFAULT_MAX_PIXELS

    from envlight.jobs import PSEUDO_HDR_NAME

    def execute(path: str, folder: Path) -> list[Path]:
        hdr = folder / PSEUDO_HDR_NAME  # the pseudo-HDR stage's output, for an LDR input (thesis order)
        source = str(hdr) if hdr.exists() else path
        panorama = read_prepared(source, params, allow_aspect=allow_aspect, max_pixels=limit)
        return cube_to_files(panorama, params, str(folder / "cubemap.exr"), "exr", dtype)

    record = {"face_size": params.face_size, "filter": params.filter, "layout": params.layout,
              "vcross_style": params.vcross_style, "dtype": dtype, "source": f"{PSEUDO_HDR_NAME} if present, else the input"}
    return StageRun("cubemap", record, execute)
