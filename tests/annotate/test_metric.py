import numpy as np

from annotate.metric import MetricView


def test_describes_a_grasp_in_millimetres_through_the_camera():
    K = np.array([[500.0, 0, 63.5], [0, 500.0, 47.5], [0, 0, 1]])
    pose = np.eye(4)
    depth = np.full((96, 128), 0.5, np.float32)
    text = MetricView(K, pose, depth).describe(np.array([64, 48, 0.3, 40, 10]))
    # 40 px at 0.5 m with f = 500 px is 40 mm; 10 px is 10 mm
    assert text == "opening 40 mm, fingers 10 mm wide, at 0.500 m"


def test_no_camera_no_description():
    view = MetricView(np.full((3, 3), np.nan), np.full((4, 4), np.nan), np.ones((8, 8), np.float32))
    assert view.describe(np.array([4, 4, 0, 2, 1])) is None
