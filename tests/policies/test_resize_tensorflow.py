"""Where TensorFlow is installed (.venv-rt1, .venv-octo), compare the resizes with SimplerEnv's TF calls.

test_policy_envs.py runs this file in .venv-rt1, so it is not skipped in CI.
"""

import numpy as np
import pytest

from ood_bench.policies import conversions as c

tf = pytest.importorskip("tensorflow")


def _rendered_like_frame():
    # smooth shading plus a sharp-edged object, like a render after the green screen
    import cv2

    rng = np.random.default_rng(0)
    frame = cv2.GaussianBlur(rng.integers(0, 256, (512, 640, 3), dtype=np.uint8), (0, 0), 3)
    frame[200:300, 100:400] = (250, 20, 20)
    return frame


def test_rt1_resize_with_pad_equals_tensorflow():
    frame = _rendered_like_frame()
    expected = tf.cast(tf.image.resize_with_pad(frame, target_width=320, target_height=256), tf.uint8).numpy()
    np.testing.assert_array_equal(c.resize_with_pad(frame, (320, 256)), expected)


def _simpler_env_octo_resize(frame):
    resized = tf.image.resize(frame, (256, 256), method="lanczos3", antialias=True)
    return tf.cast(tf.clip_by_value(tf.round(resized), 0, 255), tf.uint8).numpy()


def test_octo_resize_is_tensorflows_lanczos3_where_tensorflow_imports():
    assert c.lanczos_backend("lanczos") == "tensorflow" and c.lanczos_backend("lanczos_pillow") == "pillow"
    frame = _rendered_like_frame()
    np.testing.assert_array_equal(c.resize_lanczos(frame, (256, 256), backend="tensorflow"),
                                  _simpler_env_octo_resize(frame))


def test_pillow_fallback_is_within_a_few_grey_levels_of_tensorflow():
    frame = _rendered_like_frame()
    difference = np.abs(c.resize_lanczos(frame, (256, 256), backend="pillow").astype(int)
                        - _simpler_env_octo_resize(frame))
    assert difference.max() <= 4 and (difference > 0).mean() < 0.2
