"""DICOM as the cath lab exports it: compressed XA multi-frame files decode exactly and plan a route.

JPEG Lossless (Process 14, selection value 1) is the usual transfer syntax of XA cine runs; JPEG 2000 and JPEG-LS
are the other common ones. The files are written here: JPEG 2000 with pydicom's encoder (pylibjpeg-openjpeg), JPEG
Lossless SV1 with imagecodecs (libjpeg-turbo; pydicom has no encoder for it) and JPEG-LS with imagecodecs (CharLS;
pydicom's JPEG-LS encoder needs pyjpegls), both encapsulated with pydicom. Decoding uses the ``dicom`` extra
(pylibjpeg + pylibjpeg-libjpeg for JPEG Lossless and JPEG-LS, -openjpeg for JPEG 2000); without it these tests skip
with a reason.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from test_bad_input import run_plan
from test_pipeline import cross_image, darkness_run

from angionav.data.io import load_image

pydicom = pytest.importorskip("pydicom")
from pydicom.uid import JPEG2000Lossless, JPEGLosslessSV1, JPEGLSLossless  # noqa: E402

SIZE = 64
BITS = 12  # bits stored; the JPEG-LS file has 8 (XA runs come with 8, 10 or 12)


def _decodable(uid) -> bool:
    from pydicom.pixels import get_decoder

    return get_decoder(uid).is_available


def _frames(bits: int = BITS) -> np.ndarray:
    """(3, H, W) uint16 (uint8 for 8 bits): frame 1 shows the contrast-filled vessels, 0 and 2 fainter ones."""
    image, _ = cross_image(SIZE)
    full = 2**bits - 1
    dtype = np.uint8 if bits <= 8 else np.uint16
    contrast = np.round(image * full).astype(dtype)  # vessels 0.25, background 0.8 of full range
    faint = np.round(np.where(image < 0.5, 0.7, 0.8) * full).astype(dtype)
    frames = np.stack([faint, contrast, faint])
    frames[:, 0, 0] = full  # pin each frame's range: the reader stretches min..max
    frames[:, 0, 1] = 0
    return frames


def _dataset(frames: np.ndarray, bits: int = BITS):
    from pydicom.dataset import Dataset, FileMetaDataset
    from pydicom.uid import ExplicitVRLittleEndian, XRayAngiographicImageStorage, generate_uid

    meta = FileMetaDataset()
    meta.MediaStorageSOPClassUID = XRayAngiographicImageStorage
    meta.MediaStorageSOPInstanceUID = generate_uid()
    meta.TransferSyntaxUID = ExplicitVRLittleEndian
    ds = Dataset()
    ds.file_meta = meta
    ds.SOPClassUID, ds.SOPInstanceUID = meta.MediaStorageSOPClassUID, meta.MediaStorageSOPInstanceUID
    ds.Modality = "XA"
    ds.Rows, ds.Columns = frames.shape[-2:]
    ds.NumberOfFrames = frames.shape[0]
    ds.SamplesPerPixel, ds.PhotometricInterpretation = 1, "MONOCHROME2"
    ds.BitsAllocated, ds.BitsStored, ds.HighBit = frames.dtype.itemsize * 8, bits, bits - 1
    ds.PixelRepresentation = 0
    ds.PixelSpacing = [0.3, 0.3]
    ds.PixelData = frames.tobytes()
    return ds


def write_jpeg_lossless_sv1(path: Path, frames: np.ndarray) -> Path:
    """An XA multi-frame file in JPEG Lossless, Non-Hierarchical, First-Order Prediction (Process 14, SV1)."""
    imagecodecs = pytest.importorskip("imagecodecs", reason="imagecodecs (dev extra) encodes JPEG Lossless")
    from pydicom.encaps import encapsulate

    ds = _dataset(frames)
    encoded = [imagecodecs.jpeg8_encode(f, lossless=True, predictor=1, bitspersample=BITS) for f in frames]
    assert all(b"\xff\xc3" in e[:64] for e in encoded)  # SOF3: lossless, Huffman
    ds.PixelData = encapsulate(encoded)
    ds["PixelData"].VR = "OB"
    ds["PixelData"].is_undefined_length = True
    ds.file_meta.TransferSyntaxUID = JPEGLosslessSV1
    ds.save_as(path, enforce_file_format=True)
    return path


def write_jpeg2000_lossless(path: Path, frames: np.ndarray) -> Path:
    """An XA multi-frame file in JPEG 2000 Image Compression (Lossless Only), encoded by pydicom."""
    from pydicom.pixels import get_encoder

    if not get_encoder(JPEG2000Lossless).is_available:
        pytest.skip("no JPEG 2000 encoder (pylibjpeg-openjpeg, in the dicom extra)")
    ds = _dataset(frames)
    ds.compress(JPEG2000Lossless)
    ds.save_as(path, enforce_file_format=True)
    return path


def write_jpegls_lossless(path: Path, frames: np.ndarray) -> Path:
    """An 8-bit XA multi-frame file in JPEG-LS Lossless Image Compression (1.2.840.10008.1.2.4.80)."""
    imagecodecs = pytest.importorskip("imagecodecs", reason="imagecodecs (dev extra) encodes JPEG-LS")
    from pydicom.encaps import encapsulate

    assert frames.dtype == np.uint8
    ds = _dataset(frames, bits=8)
    encoded = []
    for f in frames:
        stream = imagecodecs.jpegls_encode(f)  # level=None: NEAR = 0, lossless
        sof = stream.index(b"\xff\xf7")  # SOF55, JPEG-LS; CharLS puts a SPIFF header (APP8) before it: dropped
        stream = b"\xff\xd8" + stream[sof:]
        assert stream[4:7] == b"\x00\x0b\x08"  # SOF55 length 11, sample precision P = 8 bits
        sos = stream.index(b"\xff\xda")
        ns = stream[sos + 4]
        assert stream[sos + 5 + 2 * ns] == 0  # NEAR = 0: lossless
        encoded.append(stream)
    ds.PixelData = encapsulate(encoded)
    ds["PixelData"].VR = "OB"
    ds["PixelData"].is_undefined_length = True
    ds.file_meta.TransferSyntaxUID = JPEGLSLossless
    ds.save_as(path, enforce_file_format=True)
    return path


WRITERS = {  # name: (writer, transfer syntax, bits stored)
    "jpeg_lossless_sv1": (write_jpeg_lossless_sv1, JPEGLosslessSV1, BITS),
    "jpeg2000_lossless": (write_jpeg2000_lossless, JPEG2000Lossless, BITS),
    "jpegls_lossless": (write_jpegls_lossless, JPEGLSLossless, 8),
}


@pytest.fixture(params=sorted(WRITERS))
def compressed(request, tmp_path: Path) -> tuple[Path, np.ndarray, int]:
    write, uid, bits = WRITERS[request.param]
    if not _decodable(uid):
        pytest.skip(f"no decoder for {uid.name}: pip install '.[dicom]'")
    frames = _frames(bits)
    path = write(tmp_path / f"{request.param}.dcm", frames)
    header = pydicom.dcmread(path, stop_before_pixels=True)
    assert header.file_meta.TransferSyntaxUID == uid and header.BitsStored == bits
    return path, frames, bits


def test_compressed_frames_decode_exactly(compressed) -> None:
    path, frames, bits = compressed
    for k in range(len(frames)):
        out = load_image(path, frame=k)
        assert out.num_frames == 3 and out.frame == k and out.format == "DICOM"
        np.testing.assert_allclose(out.image, frames[k] / (2**bits - 1), atol=1e-6)
    assert load_image(path).spacing == (0.3, 0.3)


def test_plan_a_route_on_a_compressed_cine_run(compressed, tmp_path: Path, capsys) -> None:
    """plan.py segments the contrast frame (a known 'trained' segmenter), no mask given, and finds the route
    the same image gives as an uncompressed PNG."""
    import cv2

    path, frames, bits = compressed
    seg = darkness_run(tmp_path / "seg", image_size=SIZE)
    png = tmp_path / "frame1.png"
    cv2.imwrite(str(png), np.round(frames[1] / (2**bits - 1) * 255).astype(np.uint8))
    records = []
    for image, name in ((path, "dcm"), (png, "png")):
        frame = ["frame=1"] if name == "dcm" else []
        code, err = run_plan(
            [
                f"image={image}",
                "source=[6,32]",
                "target=[49,6]",
                "planner=dijkstra",
                *frame,
                f"segmentation_run={seg}",
                f"out_dir={tmp_path / name}",
            ],
            capsys,
        )
        assert code == 0, err
        records.append(json.loads((tmp_path / name / f"{image.stem}_{image.suffix[1:]}_dijkstra.json").read_text()))
    dcm, ref = records
    assert len(dcm["route_xy"]) > 10 and dcm["route_xy"] == ref["route_xy"]
    assert dcm["route_xy"][0] != dcm["route_xy"][-1]
