"""The depth probe's fitting and scoring, and on the rendered scenes its calibration: an encoder whose features
carry the depth (control:depth) gets delta < 1.25 above 0.9, one whose features carry nothing (control:noise) far
below it; results, figure and page written, features cached, bad input refused."""

import json
import shutil
import time

import numpy as np
import pytest

from ood_bench.revla.probe.metrics import depth_metrics
from ood_bench.revla.probe.ridge import fit_ridge
from ood_bench.revla.probe.targets import Targets


def test_metrics():
    truth = np.log(np.array([0.5, 1.0, 2.0, 4.0]))
    assert depth_metrics(truth, truth) == dict(n=4, rmse=0.0, absrel=0.0, delta1=1.0)
    doubled = depth_metrics(truth + np.log(2.0), truth)
    assert doubled["delta1"] == 0.0 and doubled["absrel"] == pytest.approx(1.0)
    assert doubled["rmse"] == pytest.approx(np.sqrt(np.mean(np.array([0.5, 1, 2, 4]) ** 2)))
    mixed = depth_metrics(truth + np.log([1.2, 1.3, 1 / 1.2, 1.0]), truth)
    assert mixed["delta1"] == 0.75


def test_ridge_recovers_a_linear_map_and_shrinks_noise_to_the_mean():
    rng = np.random.default_rng(0)
    x = rng.standard_normal((3000, 12))
    groups = np.repeat(np.arange(6), 500)
    weights = rng.standard_normal(12)
    exact = fit_ridge(x, x @ weights + 0.7, groups)
    np.testing.assert_allclose(exact.predict(x), x @ weights + 0.7, atol=1e-3)
    assert exact.ridge == 1e-6  # cross-validation: the smallest ridge for an exact linear map
    assert min(exact.cv_rmse.values()) == exact.cv_rmse["1e-06"] < 1e-3
    noise = fit_ridge(x[:1500], rng.standard_normal(1500) + 3.0, groups[:1500])  # features that explain nothing
    assert min(noise.cv_rmse, key=noise.cv_rmse.get) == f"{noise.ridge:g}"
    fresh = rng.standard_normal(1500) + 3.0
    rmse = np.sqrt(np.mean((noise.predict(x[1500:]) - fresh) ** 2))
    assert rmse < 1.02 * np.sqrt(np.mean((fresh - 3.0) ** 2))  # no worse than the mean on new data
    assert abs(noise.predict(x[1500:]).mean() - 3.0) < 0.1


def test_targets_are_each_patch_s_mean_log_depth_over_the_pixels_with_depth():
    depth = np.ones((512, 640), np.float32)
    depth[:32, :40] = np.e  # the first patch's block (40 x 32 pixels of the frame per 14-pixel patch of 224)
    depth[32:64, :20] = 0.0  # half of the next block has no depth
    depth[32:64, 20:40] = np.e**2
    rendered = np.zeros_like(depth, bool)
    rendered[:, 600:] = True
    targets = Targets.of(dict(depth=depth, rendered=rendered), (16, 16))
    assert targets.log_depth[0, 0] == pytest.approx(1.0) and targets.log_depth[1, 0] == pytest.approx(2.0)
    assert targets.valid[1, 0] and targets.valid.all() and targets.log_depth[5, 5] == pytest.approx(0.0)
    assert targets.rendered[:, 15].all() and not targets.rendered[:, :15].any()
    depth[32:64, :21] = 0.0
    assert not Targets.of(dict(depth=depth, rendered=rendered), (16, 16)).valid[1, 0]  # under half with depth


def test_the_dpt_head_is_the_same_for_the_same_seed():
    pytest.importorskip("torch")
    from ood_bench.revla.probe.dpt import train_dpt

    rng = np.random.default_rng(0)
    features = rng.standard_normal((6, 4, 16, 16, 8)).astype(np.float32)
    targets = np.repeat(np.repeat(features[:, -1, :, :, 0], 4, axis=1), 4, axis=2) * 0.3
    valid = np.ones(targets.shape, bool)
    runs = [train_dpt(features, targets, valid, steps=12, seed=seed, progress=False) for seed in (3, 3, 4)]
    first, again, other = (predict(features) for predict, _ in runs)
    assert first.shape == (6, 64, 64)
    np.testing.assert_array_equal(first, again)
    assert not np.array_equal(first, other)
    assert runs[0][1][-1][1] < runs[0][1][0][1]  # the loss went down


# --- on the rendered scenes --------------------------------------------------------------------------------


def _probe(capsys, data, out, *args):
    from revlakit import run_cli

    status, stdout, err = run_cli(capsys, "probe", "depth", "--data", str(data), "--out", str(out), "--quiet", *args)
    assert status == 0, err
    return stdout


@pytest.mark.slow
def test_the_probe_separates_an_encoder_that_carries_depth_from_one_that_does_not(probe_data, tmp_path, capsys):
    out = tmp_path / "probe"
    started = time.perf_counter()
    for encoder in ("control:depth", "control:noise", "control:position"):
        _probe(capsys, probe_data, out, "--encoder", encoder)
    seconds = time.perf_counter() - started
    results = json.loads((out / "probe.json").read_text())
    by_label = {r["label"]: r for r in results["runs"].values()}
    depth, noise, position = (by_label[f"control:{k}"]["test"] for k in ("depth", "noise", "position"))
    suites = ["horizontal", "vertical", "standing", "single", "distractor"]
    assert set(depth) == set(suites) | {"all"}
    assert depth["all"]["all"]["delta1"] > 0.9
    assert all(depth[s]["all"]["delta1"] > 0.9 for s in suites)
    assert noise["all"]["all"]["delta1"] < 0.5 and noise["all"]["all"]["delta1"] < depth["all"]["all"]["delta1"] - 0.4
    assert noise["all"]["all"]["absrel"] > 3 * depth["all"]["all"]["absrel"]
    assert depth["all"]["rendered"]["delta1"] > 0.8 and depth["all"]["rendered"]["n"] > 20
    # the fixed camera alone explains much of a scene's depth (the table and floor), little of the robot's
    assert position["all"]["rendered"]["delta1"] < depth["all"]["rendered"]["delta1"]
    print(f"\nprobe on {len(results['runs'])} control encoders in {seconds:.1f} s: " + ", ".join(
        f"{k} delta1 {v['all']['all']['delta1']:.3f} (rendered {v['all']['rendered']['delta1']:.3f})"
        for k, v in (("depth", depth), ("noise", noise), ("position", position))))
    rows = (out / "probe.csv").read_text().splitlines()
    assert rows[0].startswith("label,head,suite,region") and len(rows) == 1 + 3 * 6 * 2
    assert (out / "figure.png").stat().st_size > 10_000 and "control:depth" in (out / "index.html").read_text()
    from PIL import Image

    assert Image.open(out / "figure.png").size[0] > 5 * 160  # input, truth, three encoders
    # and the report shows them: found under the results root by their probe.json, or named with --probe
    from test_report import OPENVLA, write_run

    from ood_bench.report import build_report

    results_root = tmp_path / "results"
    write_run(results_root, "openvla-run", "openvla", OPENVLA)
    report = build_report(results_root, tmp_path / "report", probes=[out])
    page = report.index.read_text()
    assert 'id="probe"' in page and "control:depth" in page and "Depth probe" in page
    assert (tmp_path / "report" / "probe" / "0" / "figure.png").is_file()
    shutil.copytree(out, results_root / "probe")
    page = build_report(results_root, tmp_path / "report").index.read_text()
    assert page.count('class="probe"') == 1 and "control:noise" in page


@pytest.mark.slow
def test_features_are_cached_and_a_dpt_head_trains(probe_data, tmp_path, capsys):
    out = tmp_path / "probe"
    _probe(capsys, probe_data, out, "--encoder", "control:depth")
    cache = sorted((probe_data / "features").glob("control-depth-*/*.npy"))
    assert len(cache) == 20
    stamps = [p.stat().st_mtime_ns for p in cache]
    _probe(capsys, probe_data, out, "--encoder", "control:depth")
    assert [p.stat().st_mtime_ns for p in cache] == stamps  # read back, not recomputed
    text = _probe(capsys, probe_data, out, "--encoder", "control:depth", "--head", "dpt", "--dpt-steps", "60")
    assert "(dpt)" in text
    runs = json.loads((out / "probe.json").read_text())["runs"]
    dpt = next(r for r in runs.values() if r["head"] == "dpt")
    assert dpt["prediction_grid"] == [64, 64] and dpt["fit"]["steps"] == 60 and len(runs) == 2
    assert dpt["test"]["all"]["all"]["delta1"] > 0.5


@pytest.mark.slow
def test_bad_probe_input_is_one_line_and_writes_nothing(probe_data, tmp_path, capsys):
    from revlakit import run_cli

    out = tmp_path / "out"
    cases = [
        (["--data", str(probe_data), "--encoder", "control:sound"], "unknown control encoder"),
        (["--data", str(tmp_path / "none"), "--encoder", "control:depth"], "holds no probe dataset"),
        (["--data", str(probe_data), "--policy", "rt-1-x"], "runs the 'rt1x' adapter"),
        (["--data", str(probe_data), "--policy", "nobody"], "unknown policy"),
        (["--data", str(probe_data), "--encoder", "control:depth", "--backbone", "clip"], "invalid choice"),
        (["--data", str(probe_data), "--encoder", "control:depth", "--checkpoint", "x"], "--checkpoint goes with"),
    ]
    for args, match in cases:
        status, _, err = run_cli(capsys, "probe", "depth", "--out", str(out), *args)
        assert status == 2 and len(err.strip().splitlines()) == 1 and match in err, err
        assert not out.exists()
    (tmp_path / "busy").mkdir()
    (tmp_path / "busy" / "notes.txt").write_text("mine")
    status, _, err = run_cli(capsys, "probe", "depth", "--out", str(tmp_path / "busy"), "--data", str(probe_data),
                             "--encoder", "control:depth")
    assert status == 2 and "holds no probe results" in err and sorted(p.name for p in (tmp_path / "busy").iterdir()) == [
        "notes.txt"]
