"""The converters' image decoders give exactly what OpenCV and tifffile give, for every layout."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import tifffile

from graspdata.convert.images import decode_grey, decode_rgb, read_tiff

RNG = np.random.default_rng(0)


def png(image: np.ndarray) -> bytes:
    ok, data = cv2.imencode(".png", image)
    assert ok
    return data.tobytes()


def opencv_rgb(data: bytes) -> np.ndarray:
    return cv2.cvtColor(cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)


@pytest.mark.parametrize(
    "image",
    [
        RNG.integers(0, 256, (20, 30, 3), dtype=np.uint8),  # 8-bit colour: the fast path
        RNG.integers(0, 256, (20, 30, 4), dtype=np.uint8),  # alpha is dropped
        RNG.integers(0, 256, (20, 30), dtype=np.uint8),  # grey becomes three equal channels
        RNG.integers(0, 65536, (20, 30, 3), dtype=np.uint16),  # 16-bit is scaled as OpenCV does
    ],
    ids=["rgb8", "rgba8", "grey8", "rgb16"],
)
def test_rgb_is_what_opencv_decodes_in_rgb_order(image):
    data = png(image)
    decoded = decode_rgb(data)
    assert decoded.dtype == np.uint8 and decoded.shape == (20, 30, 3)
    assert np.array_equal(decoded, opencv_rgb(data))
    if image.ndim == 3 and image.dtype == np.uint8:
        assert np.array_equal(decoded, image[..., 2::-1])  # the BGR image written, as RGB


def test_a_jpeg_decodes_through_opencv():
    ok, data = cv2.imencode(".jpg", RNG.integers(0, 256, (16, 16, 3), dtype=np.uint8))
    assert ok and np.array_equal(decode_rgb(data.tobytes()), opencv_rgb(data.tobytes()))


@pytest.mark.parametrize(
    "image",
    [RNG.integers(0, 256, (20, 30), dtype=np.uint8), RNG.integers(0, 256, (20, 30, 3), dtype=np.uint8)],
)
def test_grey_is_what_opencv_decodes(image):
    data = png(image)
    expected = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_GRAYSCALE)
    assert np.array_equal(decode_grey(data), expected)


def test_damaged_pngs_are_none():
    data = png(RNG.integers(0, 256, (40, 40, 3), dtype=np.uint8))
    for damaged in (data[: len(data) // 2], b"\x89PNG\r\n\x1a\n" + b"\x00" * 40, b"not an image"):
        assert decode_rgb(damaged) is None
        assert decode_grey(damaged) is None


def test_tiffs_read_as_tifffile_reads_them(tmp_path):
    depth = RNG.random((24, 32)).astype(np.float32)
    depth[3, 4] = np.nan
    cases = {
        "plain.tiff": {"data": depth},
        "lzw.tiff": {"data": depth, "compression": "lzw"},
        "stack.tiff": {"data": np.stack([depth, depth])},  # one series of two pages: stays 3-D
        "column.tiff": {"data": depth[..., None]},  # squeezed
    }
    for name, kwargs in cases.items():
        path = tmp_path / name
        tifffile.imwrite(path, **kwargs)
        expected = np.squeeze(tifffile.imread(path))
        got = read_tiff(path)
        assert got.shape == expected.shape and np.array_equal(got, expected, equal_nan=True), name


def test_a_damaged_tiff_raises_tifffiles_error(tmp_path):
    path = tmp_path / "cut.tiff"
    tifffile.imwrite(path, np.ones((64, 64), np.float32), compression="lzw")
    path.write_bytes(path.read_bytes()[:100])
    with pytest.raises(Exception) as raised:
        read_tiff(path)
    with pytest.raises(type(raised.value)):
        tifffile.imread(path)
