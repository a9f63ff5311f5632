"""All file input and output of envlight: panoramas in, artefacts out (atomically).

Nothing else in the package opens a file. Readers return the array convention of
:mod:`envlight.frame`; writers never leave a partial file behind (temp file + rename).
The public names are re-exported here (``from envlight import io; io.read_panorama(...)``);
the modules:

* :mod:`~envlight.io.panorama` — :class:`Panorama`, what the readers return
  (:meth:`Panorama.from_array` for an array in memory);
* :mod:`~envlight.io.read` — :func:`read_panorama`, :func:`read_ldr_frame`;
* :mod:`~envlight.io.headers` — file types, :func:`read_image_size` and the size checks;
* :mod:`~envlight.io.decode` — decoding to linear light, the strip-wise fast paths;
* :mod:`~envlight.io.exr` — EXR header attributes, the EXR and Radiance writers;
* :mod:`~envlight.io.merged` — the merged-EXR saturation contract and :func:`write_merge`;
* :mod:`~envlight.io.photo` — EXIF/XMP metadata and exposure times;
* :mod:`~envlight.io.files` — the atomic writer, JSON, output folders, image lists;
* :mod:`~envlight.io.libs` — OpenCV, Pillow and native-stderr handling.
"""

from __future__ import annotations

from envlight import DEFAULT_MAX_PIXELS
from envlight.errors import ImageShapeError, InputError, OutputError, ParameterError
from envlight.io.decode import FLOAT_CEILING, FLOAT_FLOOR
from envlight.io.exr import EXR_COMPRESSIONS, HALF_MAX, read_exr_attributes, write_exr, write_hdr
from envlight.io.files import (
    JsonLinesWriter,
    check_output_dir,
    dumps_json,
    file_sha256,
    list_images,
    read_data_table,
    read_json,
    write_bytes,
    write_image,
    write_json,
)
from envlight.io.headers import HDR_SUFFIXES, LDR_SUFFIXES, SUPPORTED_SUFFIXES, read_image_size
from envlight.io.merged import CLIPPED_VALUE_ATTRIBUTE, merged_panorama, with_merge_saturation, write_merge
from envlight.io.panorama import Panorama
from envlight.io.photo import (
    EXIF_TAGS,
    GPS_TAGS,
    METADATA_ATTRIBUTES,
    RawPhotoMetadata,
    photo_metadata_attributes,
    read_exposure_time,
    read_photo_metadata,
)
from envlight.io.read import REDUCE_FACTORS, read_codes, read_ldr_frame, read_panorama

__all__ = [
    "CLIPPED_VALUE_ATTRIBUTE", "DEFAULT_MAX_PIXELS", "EXIF_TAGS", "EXR_COMPRESSIONS", "FLOAT_CEILING", "FLOAT_FLOOR",
    "GPS_TAGS", "HALF_MAX", "HDR_SUFFIXES", "LDR_SUFFIXES", "METADATA_ATTRIBUTES", "REDUCE_FACTORS", "SUPPORTED_SUFFIXES",
    "ImageShapeError", "InputError", "JsonLinesWriter", "OutputError", "Panorama", "ParameterError", "RawPhotoMetadata",
    "check_output_dir", "dumps_json", "file_sha256", "list_images", "merged_panorama", "photo_metadata_attributes",
    "read_data_table", "read_exposure_time", "read_exr_attributes", "read_image_size", "read_json", "read_codes", "read_ldr_frame",
    "read_panorama", "read_photo_metadata", "with_merge_saturation", "write_bytes", "write_exr", "write_hdr",
    "write_image", "write_json", "write_merge",
]
