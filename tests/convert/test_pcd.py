import numpy as np
import pytest

from graspdata.convert.pcd import camera_z_image, range_image, read_pcd
from graspdata.errors import SampleError
from tests.fake_cornell import CAMERA, SIZE, write_pcd

HEADER = "# .PCD v.7 - Point Cloud Data file format\nFIELDS x y z rgb index\nCOUNT 1 1 1 1 1\n"


def pcd(tmp_path, rows: list[str], points: int | None = None, data: str = "ascii"):
    path = tmp_path / "pcd0100.txt"
    n = len(rows) if points is None else points
    path.write_text(HEADER + f"POINTS {n}\nDATA {data}\n" + "".join(rows))
    return path


def test_reads_fields_with_crlf_and_trailing_spaces(tmp_path):
    path = tmp_path / "pcd0100.txt"
    text = HEADER + "POINTS 2\nDATA ascii\n1000 0 0 4.2108e+06 5  \n3 4 0 1.7e7 641\n"
    path.write_bytes(text.replace("\n", "\r\n").encode())
    cloud = read_pcd(path)
    assert list(cloud.columns) == ["x", "y", "z", "rgb", "index"]
    assert np.array_equal(cloud.column("index"), [5, 641])
    assert np.array_equal(cloud.xyz(), [[1000, 0, 0], [3, 4, 0]])


def test_column_types_follow_the_header(tmp_path):
    path = tmp_path / "pcd0100.txt"
    path.write_text(HEADER + "SIZE 4 4 8 4 4\nTYPE F F F F U\nPOINTS 1\nDATA ascii\n1.5 2 3 4.2108e+06 7\n")
    cloud = read_pcd(path)
    assert [c.dtype for c in cloud.columns.values()] == [
        np.float32,
        np.float32,
        np.float64,
        np.float32,
        np.int64,
    ]


@pytest.mark.parametrize(
    "rows",
    [
        ["1 2 3 0 0\n", "4  5 6 0 1\n"],  # a double space in a later line
        ["1 2 3 0 0\n", "4 5 6  0 1\n"],
        [" 1 2 3 0 0\n", "4 5 6 0 1\n"],  # a leading space
        ["1\t2 3 0 0\n", "4 5 6 0 1 \n"],  # a tab, a trailing space
    ],
)
def test_irregular_spacing_reads_the_right_values(tmp_path, rows):
    cloud = read_pcd(pcd(tmp_path, rows))
    assert np.array_equal(cloud.xyz(), [[1, 2, 3], [4, 5, 6]])
    assert np.array_equal(cloud.column("index"), [0, 1])


def test_range_image_is_ggcnn_euclidean_range_in_metres_with_nan_holes(tmp_path):
    cloud = read_pcd(pcd(tmp_path, ["1000 0 0 0 5\n", "3 4 0 0 641\n", "nan nan nan 0 7\n"]))
    depth = range_image(cloud, SIZE)
    assert depth.dtype == np.float32 and depth.shape == SIZE
    assert depth[0, 5] == pytest.approx(1.0)
    assert depth[1, 1] == pytest.approx(0.005)
    assert np.isnan(depth[0, 7])
    assert np.count_nonzero(np.isfinite(depth)) == 2


def test_synthetic_cloud_range_equals_norm_of_points(tmp_path):
    truth = write_pcd(tmp_path / "pcd0100.txt", step=8)
    depth = range_image(read_pcd(tmp_path / "pcd0100.txt"), SIZE)
    rows, cols = np.divmod(truth["index"], SIZE[1])
    assert np.allclose(depth[rows, cols], np.linalg.norm(truth["xyz"], axis=1) / 1000, rtol=1e-6)
    assert np.count_nonzero(np.isfinite(depth)) == len(truth["index"])


def test_non_numeric_line_names_the_line(tmp_path):
    path = pcd(tmp_path, ["1 2 3 0 0\n", "1 2 abc 0 1\n"])
    with pytest.raises(SampleError, match=r"line 7: not a number"):
        read_pcd(path)


def test_short_row_names_the_line(tmp_path):
    with pytest.raises(SampleError, match=r"line 6: 3 values, expected 5"):
        read_pcd(pcd(tmp_path, ["1 2 3\n", "1 2 3 0 1\n"]))


def test_truncated_cloud_is_refused(tmp_path):
    with pytest.raises(SampleError, match="truncated point cloud: 2 points, header says 5"):
        read_pcd(pcd(tmp_path, ["1 2 3 0 0\n", "1 2 3 0 1\n"], points=5))


def test_binary_pcd_is_refused(tmp_path):
    with pytest.raises(SampleError, match="only ascii"):
        read_pcd(pcd(tmp_path, [], data="binary"))


def test_no_data_line_is_not_a_pcd(tmp_path):
    path = tmp_path / "x.txt"
    path.write_text("hello\n")
    with pytest.raises(SampleError, match="no DATA line"):
        read_pcd(path)


def test_index_outside_the_image_is_refused(tmp_path):
    cloud = read_pcd(pcd(tmp_path, [f"1 2 3 0 {480 * 640}\n"]))
    with pytest.raises(SampleError, match="outside a 480x640 image"):
        range_image(cloud, SIZE)


def test_camera_z_image_is_the_true_optical_axis_depth(tmp_path):
    truth = write_pcd(tmp_path / "pcd0100.txt", step=8)
    depth, fit = camera_z_image(read_pcd(tmp_path / "pcd0100.txt"), SIZE)
    rows, cols = np.divmod(truth["index"], SIZE[1])
    assert fit.rms < 0.01
    assert np.allclose(fit.K, CAMERA.K, atol=0.05)
    assert np.allclose(depth[rows, cols], truth["z"] / 1000, atol=1e-5)
    assert np.isnan(depth[1, 1])
