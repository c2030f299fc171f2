"""Image loading: formats, bit depths, DICOM headers and frames, channel rules, resize maps."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from angionav.data.io import load_image, to_greyscale
from angionav.data.resize import Resize, plan_resize
from angionav.errors import InputImageError

ARCADE = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "arcade" / "syntax" / "val" / "images"


def _ramp(h: int = 40, w: int = 48) -> np.ndarray:
    """(H, W) uint8 with distinct rows and columns, so transposes and flips show."""
    r, c = np.mgrid[0:h, 0:w]
    return ((r * 5 + c * 2) % 256).astype(np.uint8)


def _write_dicom(path: Path, frames: np.ndarray, **attrs) -> Path:
    """Write (F, H, W) or (H, W) uint16 pixels as an uncompressed XA DICOM file."""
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
    if frames.ndim == 3:
        ds.NumberOfFrames = frames.shape[0]
    ds.SamplesPerPixel, ds.PhotometricInterpretation = 1, attrs.pop("photometric", "MONOCHROME2")
    ds.BitsAllocated, ds.BitsStored, ds.HighBit, ds.PixelRepresentation = 16, 12, 11, 0
    for key, value in attrs.items():
        setattr(ds, key, value)
    ds.PixelData = frames.astype(np.uint16).tobytes()
    ds.save_as(path, enforce_file_format=True)
    return path


@pytest.mark.parametrize("suffix", [".png", ".tif"])
def test_8bit_is_divided_by_255(tmp_path: Path, suffix: str) -> None:
    raw = _ramp()
    Image.fromarray(raw).save(tmp_path / f"a{suffix}")
    out = load_image(tmp_path / f"a{suffix}")
    assert out.image.dtype == np.float32 and out.image.shape == raw.shape
    np.testing.assert_allclose(out.image, raw / 255.0, atol=1e-6)
    assert out.bit_depth == 8 and out.spacing is None


@pytest.mark.parametrize("suffix", [".png", ".tif"])
def test_16bit_is_stretched_to_its_range(tmp_path: Path, suffix: str) -> None:
    raw = _ramp().astype(np.uint16) * 16 + 100  # 12-bit data in a 16-bit container
    Image.fromarray(raw).save(tmp_path / f"a{suffix}")
    out = load_image(tmp_path / f"a{suffix}")
    expected = (raw - raw.min()) / (raw.max() - raw.min())
    np.testing.assert_allclose(out.image, expected, atol=1e-6)
    assert out.bit_depth == 16


def test_rgb_with_identical_channels_becomes_grey_and_jpeg_decodes(tmp_path: Path) -> None:
    raw = _ramp()
    Image.fromarray(np.stack([raw] * 3, -1)).save(tmp_path / "rgb.png")
    np.testing.assert_allclose(load_image(tmp_path / "rgb.png").image, raw / 255.0, atol=1e-6)
    smooth = np.tile(np.linspace(0, 255, 48).astype(np.uint8), (40, 1))
    Image.fromarray(np.stack([smooth] * 3, -1)).save(tmp_path / "rgb.jpg", quality=95)
    out = load_image(tmp_path / "rgb.jpg")
    assert out.format == "JPEG" and np.abs(out.image - smooth / 255.0).max() < 0.05


def test_colour_and_odd_channel_counts_are_refused() -> None:
    colour = np.zeros((20, 20, 3), np.uint8)
    colour[..., 0] = 200
    with pytest.raises(InputImageError, match="colour image"):
        to_greyscale(colour)
    with pytest.raises(InputImageError, match="2 channels"):
        to_greyscale(np.zeros((20, 20, 2), np.uint8))
    with pytest.raises(InputImageError, match="4 dimensions"):
        to_greyscale(np.zeros((1, 20, 20, 3), np.uint8))
    rgba = np.zeros((20, 20, 4), np.uint8)
    with pytest.raises(InputImageError, match="transparent"):
        to_greyscale(rgba)
    rgba[..., 3] = 255
    assert to_greyscale(rgba).shape == (20, 20)


def test_dicom_single_frame_spacing_and_monochrome1(tmp_path: Path) -> None:
    raw = _ramp().astype(np.uint16) * 16
    path = _write_dicom(tmp_path / "one.dcm", raw, PixelSpacing=[0.3, 0.25])
    out = load_image(path)
    assert out.format == "DICOM" and out.spacing == (0.3, 0.25) and out.spacing_source == "PixelSpacing"
    np.testing.assert_allclose(out.image, raw / raw.max(), atol=1e-6)
    inv = load_image(_write_dicom(tmp_path / "inv.dcm", raw, photometric="MONOCHROME1"))
    np.testing.assert_allclose(inv.image, 1.0 - raw / raw.max(), atol=1e-6)
    assert inv.spacing is None and inv.spacing_source == "none"


def test_dicom_imager_spacing_is_scaled_to_isocentre(tmp_path: Path) -> None:
    raw = _ramp().astype(np.uint16)
    a = load_image(
        _write_dicom(
            tmp_path / "a.dcm", raw, ImagerPixelSpacing=[0.4, 0.4], EstimatedRadiographicMagnificationFactor=1.6
        )
    )
    assert a.spacing == pytest.approx((0.25, 0.25))
    b = load_image(
        _write_dicom(
            tmp_path / "b.dcm",
            raw,
            ImagerPixelSpacing=[0.4, 0.4],
            DistanceSourceToDetector=1200,
            DistanceSourceToPatient=800,
        )
    )
    assert b.spacing == pytest.approx((0.4 * 800 / 1200, 0.4 * 800 / 1200))


def test_dicom_multiframe_frame_option(tmp_path: Path) -> None:
    base = _ramp().astype(np.uint16) * 4
    frames = np.stack([base + 2000, base, base + 1000])  # frame 1 is darkest (most contrast)
    frames[:, 0, 0] = 4095  # pin each frame's range so min-max keeps offsets visible
    frames[:, 0, 1] = 0
    path = _write_dicom(tmp_path / "cine.dcm", frames, PixelSpacing=[0.2, 0.2])
    for k in range(3):
        out = load_image(path, frame=k)
        np.testing.assert_allclose(out.image, frames[k] / 4095.0, atol=1e-6)
        assert out.frame == k and out.num_frames == 3
    assert load_image(path).frame == 1
    assert load_image(path, frame=-1).frame == 2
    with pytest.raises(InputImageError, match=r"frame 3 is out of range: the file has 3 frame\(s\)"):
        load_image(path, frame=3)


def test_bad_files_have_one_line_messages(tmp_path: Path) -> None:
    with pytest.raises(InputImageError, match="image file not found"):
        load_image(tmp_path / "nope.png")
    (tmp_path / "empty.png").write_bytes(b"")
    with pytest.raises(InputImageError, match="empty"):
        load_image(tmp_path / "empty.png")
    (tmp_path / "notes.png").write_text("hello, not an image\n")
    with pytest.raises(InputImageError, match="not a supported image"):
        load_image(tmp_path / "notes.png")
    Image.fromarray(_ramp(64, 64)).save(tmp_path / "full.png")
    data = (tmp_path / "full.png").read_bytes()
    (tmp_path / "cut.png").write_bytes(data[: len(data) // 2])
    with pytest.raises(InputImageError, match="truncated or corrupt") as info:
        load_image(tmp_path / "cut.png")
    assert "\n" not in str(info.value)
    Image.fromarray(_ramp(8, 64)).save(tmp_path / "thin.png")
    with pytest.raises(InputImageError, match="64x8 pixels"):
        load_image(tmp_path / "thin.png")
    dcm = _write_dicom(tmp_path / "x.dcm", _ramp().astype(np.uint16))
    raw = dcm.read_bytes()
    (tmp_path / "cut.dcm").write_bytes(raw[: len(raw) - 500])
    with pytest.raises(InputImageError, match="DICOM"):
        load_image(tmp_path / "cut.dcm")


def test_resize_maps_points_and_spacing() -> None:
    rs = plan_resize((100, 200), size=50)
    assert rs.model_shape == (50, 50) and rs.factor == (0.5, 0.25)
    rc = np.array([[10.0, 40.0], [99.0, 0.0]])
    np.testing.assert_allclose(rs.rc_to_original(rs.rc_to_model(rc)), rc)
    np.testing.assert_allclose(rs.rc_to_model(np.array([-0.5, -0.5])), [-0.5, -0.5])  # corners stay corners
    assert rs.spacing_to_model((0.2, 0.2)) == pytest.approx((0.4, 0.8))
    assert rs.spacing_to_model(None) == pytest.approx((2.0, 4.0))  # lengths in original pixels
    img = np.zeros((100, 200), np.float32)
    img[40:60, :] = 1.0
    small = rs.image_to_model(img)
    assert small.shape == (50, 50) and small[25].mean() == pytest.approx(1.0) and small[5].mean() == 0.0
    assert plan_resize((300, 300), None, multiple=16).model_shape == (304, 304)
    assert Resize((64, 64), (64, 64)).is_identity


@pytest.mark.real_data
def test_arcade_png_loads() -> None:
    if not ARCADE.is_dir():
        pytest.skip(f"real data not found at {ARCADE} (needs ../shared/data)")
    out = load_image(ARCADE / "1.png")
    assert out.image.shape == (512, 512) and 0.0 <= out.image.min() < out.image.max() <= 1.0
