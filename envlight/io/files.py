"""The atomic writer every artefact goes through (bytes, JSON, PNG/JPEG images), JSON
reading, output folders, a batch's image lists, JSON Lines summaries, hashes, bundled tables."""

from __future__ import annotations

import fnmatch
import hashlib
import json
import os
import tempfile
from collections.abc import Callable, Iterable
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from envlight.errors import InputError, OutputError
from envlight.io.headers import SUPPORTED_SUFFIXES, _check_exists
from envlight.io.libs import _cv2, _short


def _creation_mode() -> int:
    """The mode ``open()`` gives a new file: 0o666 less the process's umask.

    Read from ``/proc/self/status`` where Linux shows it (race-free); elsewhere set and
    restored, the brief value being the private 0o077, so a file another thread creates
    meanwhile is never more open than its caller asked.
    """
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return 0o666 & ~int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o077)
    os.umask(mask)
    return 0o666 & ~mask


def _atomic_write(path: str | os.PathLike[str], write: Callable[[str], None]) -> None:
    """Run ``write(tmp_path)`` then rename onto ``path``; no partial file on any failure.

    The file gets the mode a plain ``open()`` would give it (the caller's umask applied),
    not the temporary file's private 0600.
    """
    path = Path(path)
    directory = path.parent if str(path.parent) else Path(".")
    try:
        directory.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp" + path.suffix, dir=directory)
        os.close(fd)
    except OSError as exc:
        blocker = next((p for p in (directory, *directory.parents) if p.exists() and not p.is_dir()), None)
        if blocker is not None:
            raise OutputError(f"{path}: cannot create its folder ({blocker} is a file, not a folder)") from None
        raise OutputError(f"{path}: cannot write here ({exc.strerror or _short(exc)})") from None
    try:
        write(tmp)
        os.chmod(tmp, _creation_mode())
        os.replace(tmp, path)
    except BaseException as exc:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        if isinstance(exc, OutputError):
            raise
        if isinstance(exc, Exception):
            raise OutputError(f"{path}: could not be written ({_short(exc)})") from None
        raise


def write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""

    def write(tmp: str) -> None:
        with open(tmp, "wb") as fh:
            fh.write(data)

    _atomic_write(path, write)


def dumps_json(document: Any, *, compact: bool = False) -> str:
    """Deterministic JSON text, no NaN allowed, trailing newline; 2-space indent, or one
    line with ``compact`` (JSON Lines)."""
    if compact:
        return json.dumps(document, separators=(",", ":"), allow_nan=False, ensure_ascii=False) + "\n"
    return json.dumps(document, indent=2, allow_nan=False, ensure_ascii=False) + "\n"


def write_json(path: str | os.PathLike[str], document: Any) -> None:
    """Write ``document`` as deterministic JSON, atomically."""
    write_bytes(path, dumps_json(document).encode("utf-8"))


def read_json(path: str | os.PathLike[str]) -> Any:
    """Read a JSON artefact (e.g. a ``lights.json``); errors name the file."""
    path = Path(path)
    _check_exists(path)
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"{path}: not valid JSON ({_short(exc)})") from None
    except RecursionError:
        raise InputError(f"{path}: not valid JSON (nested too deeply)") from None


def write_image(path: str | os.PathLike[str], rgb: np.ndarray, *, quality: int = 92) -> None:
    """Write an ``(H, W, 3)`` uint8/uint16 RGB (or ``(H, W)`` grey) image as PNG/JPEG, atomically."""
    cv2 = _cv2()
    path = Path(path)
    suffix = path.suffix.lower()
    array = np.asarray(rgb)
    bgr = cv2.cvtColor(array, cv2.COLOR_RGB2BGR) if array.ndim == 3 else array
    params = [cv2.IMWRITE_JPEG_QUALITY, quality] if suffix in (".jpg", ".jpeg") else []
    ok, encoded = cv2.imencode(suffix, bgr, params)
    if not ok:
        raise OutputError(f"{path}: could not encode as {suffix[1:].upper()}")
    write_bytes(path, encoded.tobytes())


def check_output_dir(directory: str | os.PathLike[str], inputs: Iterable[str | os.PathLike[str]] = ()) -> None:
    """Raise :class:`OutputError` unless ``directory`` is, or can be created as, a writable
    folder that is neither one of the ``inputs`` nor inside one (``-o pano.jpg/sub``).

    Writability is probed for real (a temporary file, or creating and removing the first
    missing folder), so it also holds for root, for whom permission bits do not apply
    (``/proc``, read-only mounts, a parent that is a regular file). Nothing is left behind.
    """
    directory = Path(directory)
    target = directory.resolve()
    for item in inputs:
        source = Path(item)
        if source.exists() and not source.is_dir():
            resolved = source.resolve()
            if target == resolved or resolved in target.parents:
                raise OutputError(f"{directory}: output folder would be inside the input file {item}")
    probe, missing = directory, []
    while not probe.exists() and probe != probe.parent:
        missing.append(probe)
        probe = probe.parent
    if not probe.is_dir():
        where = "is an existing file" if probe == directory else f"cannot be created ({probe} is a file, not a folder)"
        raise OutputError(f"{directory}: output folder {where}")
    try:
        if missing:
            missing[-1].mkdir()
            missing[-1].rmdir()
        else:
            fd, tmp = tempfile.mkstemp(prefix=".envlight-probe.", dir=directory)
            os.close(fd)
            os.unlink(tmp)
    except OSError as exc:
        raise OutputError(f"{directory}: output folder is not writable ({exc.strerror or _short(exc)})") from None


def file_sha256(path: str | os.PathLike[str]) -> str:
    """Hex SHA-256 of a file's bytes (for manifests and caching)."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def list_images(directory: str | os.PathLike[str], pattern: str | None = None, *, recursive: bool = False) -> list[Path]:
    """Image files in ``directory`` (sorted by path, so every run sees the same order).

    ``pattern``: a glob on the file name (``'*.jpg'``; matched case-insensitively), default
    every :data:`SUPPORTED_SUFFIXES` file; ``recursive`` descends into sub-folders. Hidden
    files and folders (``.name``) are skipped (temp files of atomic writes are hidden).
    """
    root = Path(directory)
    if not root.is_dir():
        raise InputError(f"{root}: not a folder")
    found: list[Path] = []
    for folder, subdirs, files in os.walk(root):
        subdirs[:] = sorted(d for d in subdirs if not d.startswith(".")) if recursive else []
        for name in files:
            if name.startswith("."):
                continue
            lower = name.lower()
            if fnmatch.fnmatchcase(lower, pattern.lower()) if pattern else lower.endswith(SUPPORTED_SUFFIXES):
                found.append(Path(folder) / name)
    return sorted(found)


class JsonLinesWriter:
    """Append JSON Lines records to a file, flushed per line (a summary that survives an
    interrupted run). Opening truncates the file; errors raise :class:`OutputError`."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._fh = open(self.path, "w", encoding="utf-8")  # noqa: SIM115 - closed in close()
        except OSError as exc:
            raise OutputError(f"{self.path}: cannot write here ({exc.strerror or _short(exc)})") from None

    def write(self, record: Any) -> None:
        try:
            self._fh.write(dumps_json(record, compact=True))
            self._fh.flush()
        except OSError as exc:
            raise OutputError(f"{self.path}: could not be written ({_short(exc)})") from None

    def close(self) -> None:
        self._fh.close()

    def __enter__(self) -> JsonLinesWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def read_data_table(name: str) -> np.ndarray:
    """A numeric CSV table bundled in ``envlight/data/`` (``#`` lines are comments)."""
    text = resources.files("envlight").joinpath("data", name).read_text(encoding="utf-8")
    rows = [line.split(",") for line in text.splitlines() if line.strip() and not line.startswith("#")]
    return np.array(rows, dtype=np.float64)
