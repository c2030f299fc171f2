"""Reading angiograms from disk: PNG, JPEG, TIFF (8 or 16 bit) and DICOM (incl. XA multi-frame cine runs).

Every loader returns a :class:`LoadedImage`: an (H, W) float32 image in [0, 1] (vessels dark, as the
models were trained), the pixel spacing in mm when the file says it, and where it came from. Anything
wrong with the file raises :class:`~angionav.errors.InputImageError` with a one-line message.

Intensity policy: 8-bit data is divided by 255 (as the training images); deeper data (16-bit PNG/TIFF,
DICOM after its modality and VOI LUTs) is stretched from its own min..max, because 16-bit containers
usually hold 10-14-bit detector values. DICOM ``MONOCHROME1`` (high = dark) is inverted.
The map between an image's grid and the model's input grid is in :mod:`angionav.data.resize`.
"""

from __future__ import annotations

import contextlib
import logging
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from angionav.errors import InputImageError, one_line

MIN_SIDE = 16
"""Smallest accepted image side in pixels: below it no vessel graph can be built."""
DEFAULT_MAX_PIXELS = 50_000_000
"""Largest decoded image (width x height) accepted unless the caller says otherwise (about 7000 x 7000)."""
_CHANNEL_TOLERANCE = 0.02
"""Channels differing by at most this (fraction of full range) count as identical (JPEG chroma noise)."""
_MAGIC = {b"\x89PNG\r\n\x1a\n": "PNG", b"\xff\xd8\xff": "JPEG", b"II*\x00": "TIFF", b"MM\x00*": "TIFF"}


@dataclass
class LoadedImage:
    """A greyscale angiogram ready for the pipeline.

    Attributes:
        image: (H, W) float32 in [0, 1].
        spacing: (s_row, s_col) mm per pixel, or None when the file gives none.
        spacing_source: which header gave ``spacing`` ("PixelSpacing", "ImagerPixelSpacing/magnification", ...)
            or "none".
        path: the file it was read from ("" for an array).
        format: "PNG", "JPEG", "TIFF", "DICOM" or "array".
        bit_depth: bits per sample of the stored data.
        frame: frame index used, for multi-frame files (else 0); num_frames: frames in the file.
    """

    image: np.ndarray
    spacing: tuple[float, float] | None
    spacing_source: str
    path: str
    format: str
    bit_depth: int
    frame: int = 0
    num_frames: int = 1


def sniff_format(path: str | Path) -> str:
    """Check that ``path`` is a readable, non-empty file and tell its format from its first bytes.

    Returns:
        "PNG", "JPEG", "TIFF" or "DICOM".
    Raises:
        InputImageError: missing, a directory, empty, or not one of the supported formats.
    """
    p = Path(path)
    if not p.exists():
        raise InputImageError(f"image file not found: {p}")
    if p.is_dir():
        raise InputImageError(f"expected an image file but got a directory: {p}")
    if p.stat().st_size == 0:
        raise InputImageError(f"image file is empty (0 bytes): {p}")
    with open(p, "rb") as fh:
        head = fh.read(132)
    for magic, name in _MAGIC.items():
        if head.startswith(magic):
            return name
    if head[128:132] == b"DICM" or p.suffix.lower() in (".dcm", ".dicom"):
        return "DICOM"
    raise InputImageError(f"not a supported image (PNG, JPEG, TIFF or DICOM): {p}")


def load_image(path: str | Path, frame: int | None = None, max_pixels: int | None = None) -> LoadedImage:
    """Read an angiogram file as an (H, W) float32 image in [0, 1]: the one reader of PNG/JPEG/TIFF/DICOM.

    Args:
        path: PNG, JPEG, TIFF (8/16 bit, multi-page allowed; tifffile reads what Pillow cannot) or DICOM file.
        frame: frame (page) index for multi-frame files; None picks the darkest frame, the one with
            most contrast agent in an XA cine run. Ignored for single-frame files unless it is not 0/None.
            DICOM frames are decoded one at a time (pydicom's pixel API, so installed decoder plugins apply).
        max_pixels: largest width x height accepted, checked from the header before the pixels are decoded
            (None: ``DEFAULT_MAX_PIXELS``).
    Raises:
        InputImageError: for any problem with the file, with a one-line message.
    """
    limit = DEFAULT_MAX_PIXELS if max_pixels is None else int(max_pixels)
    fmt = sniff_format(path)
    loaded = _load_dicom(path, frame, limit) if fmt == "DICOM" else _load_raster(path, fmt, frame, limit)
    h, w = loaded.image.shape
    if min(h, w) < MIN_SIDE:
        raise InputImageError(
            f"image is {w}x{h} pixels (width x height); at least {MIN_SIDE}x{MIN_SIDE} is needed: {path}"
        )
    return loaded


def check_size(width: int, height: int, limit: int, path: str | Path) -> None:
    """Refuse an image whose decoded size ``width x height`` exceeds ``limit`` pixels, before decoding it."""
    if int(width) * int(height) > limit:
        raise InputImageError(
            f"image is {width}x{height} pixels ({int(width) * int(height) / 1e6:.0f} MP), more than "
            f"the limit of {limit / 1e6:g} MP (max_image_pixels): {path}"
        )


def to_greyscale(array: np.ndarray, name: str = "image") -> np.ndarray:
    """Reduce an image array to (H, W): accepts (H, W), (H, W, 1), (1, H, W), or 3/4 identical channels.

    Args:
        array: image array, channels last or (1, H, W); an alpha channel must be fully opaque.
        name: what to call the array in error messages.
    Raises:
        InputImageError: wrong number of dimensions, an unsupported channel count, or colour content.
    """
    a = np.asarray(array)
    if a.ndim == 3 and a.shape[0] == 1 and a.shape[-1] not in (1, 3, 4):
        a = a[0]
    if a.ndim == 2:
        return a
    if a.ndim != 3:
        raise InputImageError(f"{name} has {a.ndim} dimensions {tuple(a.shape)}; expected a 2-D greyscale image (H, W)")
    channels = a.shape[-1]
    if channels == 1:
        return a[..., 0]
    if channels not in (3, 4):
        raise InputImageError(
            f"{name} has {channels} channels {tuple(a.shape)}; expected 1 (grey), 3 (RGB) or 4 (RGBA)"
        )
    full = float(np.iinfo(a.dtype).max) if np.issubdtype(a.dtype, np.integer) else 1.0
    if channels == 4 and np.any(a[..., 3].astype(np.float64) < full):
        raise InputImageError(f"{name} has a transparent alpha channel; save it as an opaque greyscale image")
    rgb = a[..., :3].astype(np.float64)
    spread = float((rgb.max(axis=-1) - rgb.min(axis=-1)).max()) / full
    if spread > _CHANNEL_TOLERANCE:
        raise InputImageError(
            f"{name} is a colour image (channels differ by up to {spread:.0%}); angiograms are greyscale, "
            "so convert it (or remove coloured annotations) first"
        )
    return a[..., 0]


def normalise_intensity(grey: np.ndarray, bit_depth: int) -> np.ndarray:
    """(H, W) stored values -> float32 in [0, 1] by the module's intensity policy.

    8-bit integers are divided by 255; floats already in [0, 1] are kept; anything else is stretched
    from its own min..max (a constant image becomes all zeros).
    """
    g = grey.astype(np.float64)
    if not np.all(np.isfinite(g)):
        raise InputImageError("image contains NaN or infinite values")
    if np.issubdtype(grey.dtype, np.integer) and bit_depth <= 8:
        return (g / 255.0).astype(np.float32)
    if np.issubdtype(grey.dtype, np.floating) and g.min() >= 0.0 and g.max() <= 1.0:
        return g.astype(np.float32)
    return _stretch(g)


def _stretch(values: np.ndarray) -> np.ndarray:
    lo, hi = float(values.min()), float(values.max())
    return np.zeros(values.shape, np.float32) if hi <= lo else ((values - lo) / (hi - lo)).astype(np.float32)


def _frame_index(n: int, frame: int | None, path: str | Path) -> int | None:
    """The checked frame index of an ``n``-frame file; None when the darkest frame is to be found."""
    if frame is None:
        return None if n > 1 else 0
    if not -n <= frame < n:
        raise InputImageError(f"frame {frame} is out of range: the file has {n} frame(s) (0..{n - 1}): {path}")
    return frame % n


def _load_raster(path: str | Path, fmt: str, frame: int | None, limit: int = DEFAULT_MAX_PIXELS) -> LoadedImage:
    from PIL import Image, UnidentifiedImageError

    pillow_limit = Image.MAX_IMAGE_PIXELS
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            # Our own limit, checked from the header before decoding, replaces Pillow's (one message for both).
            Image.MAX_IMAGE_PIXELS = None
            with Image.open(path) as img:
                Image.MAX_IMAGE_PIXELS = pillow_limit
                check_size(*img.size, limit, path)
                n_frames = int(getattr(img, "n_frames", 1))
                index = _frame_index(n_frames, frame, path)
                if index is None:  # the darkest page, decoding one page at a time
                    means = [float(np.mean(_page(img, i))) for i in range(n_frames)]
                    index = int(np.argmin(means))
                array = _page(img, index)
    except Image.DecompressionBombError as exc:
        raise InputImageError(f"image is too large to decode safely ({one_line(exc)}): {path}") from None
    except (UnidentifiedImageError, OSError, SyntaxError, ValueError, EOFError) as exc:
        if fmt != "TIFF":
            raise InputImageError(
                f"could not decode {fmt} file (truncated or corrupt: {one_line(exc)}): {path}"
            ) from None
        array, index, n_frames = _tiff_page(path, frame, limit, exc)
    finally:
        Image.MAX_IMAGE_PIXELS = pillow_limit
    grey = to_greyscale(array, name=f"{fmt} image {Path(path).name}")
    bits = 8 if grey.dtype == np.uint8 or grey.dtype == np.bool_ else 16 if grey.dtype.itemsize == 2 else 32
    if grey.dtype == np.bool_:
        grey = grey.astype(np.uint8) * 255
    try:
        image = normalise_intensity(grey, bits)
    except InputImageError as err:
        raise InputImageError(f"{err}: {path}") from None
    return LoadedImage(image, None, "none", str(path), fmt, bits, index, n_frames)


def _tiff_page(path: str | Path, frame: int | None, limit: int, pil_error: BaseException):
    """(array, index, pages) of a TIFF that Pillow cannot open (float, many samples, other codecs): tifffile."""
    import tifffile

    try:
        with tifffile.TiffFile(path) as tif:
            pages = tif.pages
            n = len(pages)
            for p in pages:
                check_size(p.imagewidth, p.imagelength, limit, path)
            index = _frame_index(n, frame, path)
            if index is None:
                index = int(np.argmin([float(np.mean(pages[i].asarray())) for i in range(n)]))
            return np.asarray(pages[index].asarray()), index, n
    except InputImageError:
        raise
    except Exception as exc:  # tifffile raises many types for a damaged file
        raise InputImageError(
            f"could not decode TIFF file (truncated or corrupt: {one_line(pil_error)}; "
            f"tifffile: {one_line(exc)}): {path}"
        ) from None


def _page(img, index: int) -> np.ndarray:
    """Decode page ``index`` of an open PIL image fully (``load`` raises on truncated data)."""
    img.seek(index)
    img.load()
    if img.mode == "P":
        return np.asarray(img.convert("RGBA" if "transparency" in img.info else "RGB"))
    if img.mode in ("I;16", "I;16B", "I;16L"):
        return np.asarray(img).astype(np.uint16)
    if img.mode == "I":
        arr = np.asarray(img)
        return arr.astype(np.uint16) if arr.min() >= 0 and arr.max() <= 65535 else arr
    return np.asarray(img)


def dicom_spacing(ds) -> tuple[tuple[float, float] | None, str]:
    """Pixel spacing (s_row, s_col) in mm from a DICOM header, and which attribute gave it.

    Order: ``PixelSpacing`` (already calibrated to the patient); then ``ImagerPixelSpacing`` (at the
    detector) divided by ``EstimatedRadiographicMagnificationFactor`` or by SID/SOD, which scales it to the
    isocentre; then ``ImagerPixelSpacing`` alone. Returns (None, "none") when none is present.
    """
    for attr in ("PixelSpacing", "ImagerPixelSpacing"):
        value = getattr(ds, attr, None)
        if value is None or len(value) != 2:
            continue
        s_row, s_col = float(value[0]), float(value[1])
        if not (s_row > 0 and s_col > 0):
            continue
        if attr == "PixelSpacing":
            return (s_row, s_col), attr
        mag = getattr(ds, "EstimatedRadiographicMagnificationFactor", None)
        sid, sod = getattr(ds, "DistanceSourceToDetector", None), getattr(ds, "DistanceSourceToPatient", None)
        if mag is not None and float(mag) > 0:
            m, how = float(mag), "ImagerPixelSpacing/EstimatedRadiographicMagnificationFactor"
        elif sid is not None and sod is not None and float(sod) > 0:
            m, how = float(sid) / float(sod), "ImagerPixelSpacing*SOD/SID"
        else:
            m, how = 1.0, "ImagerPixelSpacing (detector plane, not corrected for magnification)"
        return (s_row / m, s_col / m), how
    return None, "none"


@contextlib.contextmanager
def _quiet_pydicom():
    """pydicom's warnings and log records off while it reads a file (it both warns and logs a file's format
    quirks; a file it cannot read still raises, and that becomes the one error line)."""
    logger = logging.getLogger("pydicom")
    level = logger.level
    logger.setLevel(logging.ERROR)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            yield
    finally:
        logger.setLevel(level)


def _load_dicom(path: str | Path, frame: int | None, limit: int = DEFAULT_MAX_PIXELS) -> LoadedImage:
    import pydicom
    from pydicom.pixels import (
        apply_modality_lut,
        apply_voi_lut,
        iter_pixels,
        pixel_array,
    )

    try:
        with _quiet_pydicom():  # its format quirks ("Expected implicit VR, ...") are not the user's error lines
            ds = pydicom.dcmread(path, force=True)
    except Exception as exc:  # pydicom raises many types for a damaged file
        raise InputImageError(f"could not read DICOM file ({one_line(exc)}): {path}") from None
    if "PixelData" not in ds:
        raise InputImageError(f"DICOM file has no pixel data (not an image object): {path}")
    try:
        rows, cols = int(ds.Rows), int(ds.Columns)
        n_frames = int(getattr(ds, "NumberOfFrames", 1) or 1)
    except (AttributeError, TypeError, ValueError) as exc:
        raise InputImageError(
            f"DICOM header lacks a usable Rows/Columns/NumberOfFrames ({one_line(exc)}): {path}"
        ) from None
    check_size(cols, rows, limit, path)
    index = _frame_index(n_frames, frame, path)
    try:  # one frame decoded at a time (pydicom.pixels runs the installed decoder plugins)
        with _quiet_pydicom():
            if index is None:
                means = [float(np.mean(f)) for f in iter_pixels(ds)]
                index = int(np.argmin(means))
            pixels = pixel_array(ds, index=index) if n_frames > 1 else pixel_array(ds)
    except Exception as exc:
        raise InputImageError(
            f"could not decode DICOM pixel data (truncated, or an unsupported compression: {one_line(exc)}): {path}"
        ) from None
    samples = int(getattr(ds, "SamplesPerPixel", 1) or 1)
    grey = to_greyscale(pixels, name=f"DICOM image {Path(path).name}") if samples > 1 or pixels.ndim != 2 else pixels
    windowed = "WindowCenter" in ds or "VOILUTSequence" in ds
    try:
        values = np.asarray(apply_modality_lut(grey, ds), dtype=np.float64)
        if windowed:
            values = np.asarray(apply_voi_lut(values, ds), dtype=np.float64)
    except Exception as exc:
        raise InputImageError(f"could not apply the DICOM intensity transforms ({one_line(exc)}): {path}") from None
    bits = int(getattr(ds, "BitsStored", 8 * grey.dtype.itemsize))
    if not windowed and bits <= 8 and values.min() >= 0 and values.max() <= 255:
        image = (values / 255.0).astype(np.float32)  # same policy as an 8-bit PNG
    else:
        image = _stretch(values)
    if str(getattr(ds, "PhotometricInterpretation", "MONOCHROME2")).upper() == "MONOCHROME1":
        image = 1.0 - image
    spacing, how = dicom_spacing(ds)
    return LoadedImage(image.astype(np.float32), spacing, how, str(path), "DICOM", bits, index, n_frames)


def as_loaded(image: str | Path | np.ndarray, frame: int | None = None, max_pixels: int | None = None) -> LoadedImage:
    """A file path (see :func:`load_image`) or an (H, W) float array in [0, 1] as a LoadedImage."""
    if isinstance(image, (str, Path)):
        return load_image(image, frame, max_pixels)
    arr = np.asarray(image)
    if arr.ndim != 2:
        raise InputImageError(f"image array must be (H, W) greyscale, got shape {arr.shape}")
    return LoadedImage(arr.astype(np.float32), None, "none", "array", "array", 32)


def load_mask(mask: str | Path | np.ndarray, shape: tuple[int, int], max_pixels: int | None = None) -> np.ndarray:
    """A vessel mask file (any format :func:`load_image` reads; vessel = value >= 0.5) or array as (H, W) bool.

    Raises:
        InputImageError: unreadable, too large, or not of ``shape`` (H, W), the image's size.
    """
    if isinstance(mask, (str, Path)):
        try:
            m = load_image(mask, max_pixels=max_pixels).image >= 0.5
        except InputImageError as err:
            raise InputImageError(f"mask: {err}") from None
    else:
        m = np.asarray(mask).astype(bool)
    if m.shape != tuple(shape):
        raise InputImageError(f"mask is {m.shape[1]}x{m.shape[0]} pixels but the image is {shape[1]}x{shape[0]}")
    return m
