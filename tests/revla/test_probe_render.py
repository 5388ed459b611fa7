"""The probe's RGB-D pairs, rendered from the benchmark's own scenes: the depth is SAPIEN's camera depth in metres
(a pixel on the table top reads the camera-to-table distance), the image is the policy's frame, and the dataset is
a seeded, split, resumable set of episodes of every suite."""

import json

import numpy as np
import pytest

from ood_bench.benchmark import suites
from ood_bench.revla.errors import RevlaError
from ood_bench.revla.probe.dataset import open_dataset
from ood_bench.revla.probe.render import RenderSettings

pytestmark = pytest.mark.slow


def _table_top_hits(sample, intrinsic):
    """Per pixel: the depth at which its ray meets the table-top plane, and whether that point lies on the top face
    (2 cm inside its edges, in front of the camera)."""
    from ood_bench.sim.scene import TABLE_CENTER_XY, TABLE_HALF_XY, TABLE_TOP_Z

    to_world = np.linalg.inv(np.vstack([sample["extrinsic"], [0, 0, 0, 1]]))
    rotation, centre = to_world[:3, :3], to_world[:3, 3]
    height, width = sample["depth"].shape
    u, v = np.meshgrid(np.arange(width) + 0.5, np.arange(height) + 0.5)  # pixel centres
    rays = np.stack([u, v, np.ones_like(u)], axis=-1) @ np.linalg.inv(intrinsic).T @ rotation.T
    t = (TABLE_TOP_Z - centre[2]) / rays[..., 2]  # camera z (OpenCV) is the ray's scale: t is the z-depth
    point = centre + t[..., None] * rays
    on_top = ((np.abs(point[..., 0] - TABLE_CENTER_XY[0]) < TABLE_HALF_XY[0] - 0.02)
              & (np.abs(point[..., 1] - TABLE_CENTER_XY[1]) < TABLE_HALF_XY[1] - 0.02) & (t > 0))
    return t, on_top


def test_a_table_top_pixel_reads_the_camera_to_table_distance(probe_data):
    dataset = open_dataset(probe_data)
    intrinsic = np.asarray(dataset.manifest["camera"]["intrinsic"])
    np.testing.assert_allclose(intrinsic, [[425, 0, 320], [0, 425, 256], [0, 0, 1]])  # SIMPLER's overhead camera
    for entry in dataset.samples:
        sample = dataset.load(entry)
        expected, on_top = _table_top_hits(sample, intrinsic)
        seen = on_top & sample["table"]  # the table's pixels whose ray meets its top face
        assert seen.sum() > 50_000, entry["id"]
        error = np.abs(sample["depth"][seen] - expected[seen])
        assert error.max() < 0.01, (entry["id"], error.max())  # within 1 cm (in fact well under a millimetre)
        row, col = 400, 320  # a known point: below the image centre, on the table top in every scene
        assert seen[row, col] and abs(sample["depth"][row, col] - expected[row, col]) < 0.01
        assert 0.4 < sample["depth"][row, col] < 0.9  # the table top, 0.45 m in front of the camera there
        assert sample["rgb"].dtype == np.uint8 and sample["rgb"].shape == (512, 640, 3)
        assert sample["rendered"].any() and (sample["depth"] > 0).all()


def test_the_depth_is_maniskill_s_camera_depth_and_the_image_the_policy_s_frame(env):
    from ood_bench.revla.probe.render import camera_rgbd
    from ood_bench.sim.robot import CAMERA_UID

    obs, _ = env.reset(options={"episode": suites.find_episode("distractor/pear/004").spec})
    capture = camera_rgbd(env)
    np.testing.assert_array_equal(capture["rgb"], env.overhead_rgb(obs))  # what the policy is given
    camera = env.scene.sensors[CAMERA_UID]
    millimetres = camera.get_obs(rgb=False, depth=True, position=False, segmentation=False)["depth"][0, ..., 0].numpy()
    assert millimetres.dtype == np.int16
    np.testing.assert_allclose(capture["depth"], millimetres / 1000.0, atol=1.001e-3)  # int16 mm, truncated


def test_the_episodes_are_seeded_split_per_suite_and_cover_every_suite():
    settings = RenderSettings.create(episodes_per_suite=8, seed=0)
    drawn = settings.episodes()
    assert [e.id for e, _ in drawn] == [e.id for e, _ in RenderSettings.create(episodes_per_suite=8, seed=0).episodes()]
    assert [e.id for e, _ in drawn] != [e.id for e, _ in RenderSettings.create(episodes_per_suite=8, seed=1).episodes()]
    assert settings.suites == tuple(s.name for s in suites.definitions())
    for suite in settings.suites:
        splits = [split for e, split in drawn if e.suite == suite]
        assert splits.count("test") == 3 and splits.count("train") == 5
    assert RenderSettings.create(suites=["ood"]).suites == ("single", "distractor")


def test_rendering_resumes_and_refuses_other_settings(probe_data, tmp_path):
    from revlakit import PROBE_SETTINGS

    from ood_bench.revla.probe.render import render_dataset

    again = render_dataset(probe_data, RenderSettings.create(**PROBE_SETTINGS), progress=False)
    assert again["rendered"] == 0 and again["cached"] == 10
    with pytest.raises(RevlaError, match="other settings"):
        render_dataset(probe_data, RenderSettings.create(episodes_per_suite=3), progress=False)
    manifest = json.loads((probe_data / "dataset.json").read_text())
    assert len(manifest["samples"]) == 20 and {s["phase"] for s in manifest["samples"]} <= {"approach", "descend"}


def test_bad_render_input_is_one_line_and_writes_nothing(tmp_path, capsys):
    from revlakit import run_cli

    for args, match in ((["--suites", "sideways"], "unknown suite 'sideways'"), (["--steps", "99"], "--steps"),
                        (["--episodes-per-suite", "1"], "at least 2"), (["--test-fraction", "1.5"], "--test-fraction")):
        status, _, err = run_cli(capsys, "probe", "render", "--data", str(tmp_path / "data"), *args)
        assert status == 2 and len(err.strip().splitlines()) == 1 and match in err, err
        assert not (tmp_path / "data").exists()
