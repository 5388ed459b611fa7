"""`ood-bench run` end to end: killed and resumed, parallel, remote, physics only or rendered, then `ood-bench table`."""

import json
import os
import signal
import socket
import subprocess
import sys
import time

import pytest
from cliutil import TESTS, ood_bench
from proctools import children, running
from runkit import SLICE, outcomes, records_of, run_cmd

pytestmark = pytest.mark.slow


def test_clean_run_records_every_field(clean_run):
    records = records_of(clean_run)
    assert [r["episode_id"] for r in records] == SLICE
    for r in records:
        for key in ("run_id", "policy", "policy_config", "suite", "episode_id", "target", "orientation", "obj_x", "obj_y",
                    "robot_texture", "distractor_ids", "prompt", "success", "grasped", "consecutive_grasp", "lifted",
                    "n_lift_significant", "steps", "seconds", "error", "versions", "seed", "render_backend"):
            assert key in r, key
        assert r["policy"] == "scripted" and r["error"] == "" and 0 < r["steps"] <= r["max_steps"] == 80
        assert r["obs_mode"] == "state_dict"  # the oracle reads no image: physics only
    assert (clean_run / "records.parquet").exists() and (clean_run / "run.json").exists()
    session, = json.loads((clean_run / "run.json").read_text())["sessions"]
    assert session["episodes"] == len(SLICE) and session["workers"] == 1 and session["seconds"] > 0


def test_first_frames_are_kept_as_the_run_goes(clean_run, env):
    import cv2

    from ood_bench.benchmark import suites
    from ood_bench.benchmark.records import frame_path

    for episode_id in SLICE:
        frame = cv2.imread(str(frame_path(clean_run, episode_id)))[..., ::-1]
        assert frame.shape == (256, 320, 3)
        obs, _ = env.reset(options={"episode": suites.find_episode(episode_id).spec})
        expected = cv2.resize(env.overhead_rgb(obs), (320, 256), interpolation=cv2.INTER_AREA)
        assert abs(frame.astype(int) - expected).mean() < 3  # the same picture, up to JPEG's loss


def test_rendering_every_step_gives_the_same_records(tmp_path, clean_run):
    proc = ood_bench(*run_cmd(tmp_path, "--run-name", "rendered", "--render"))
    assert proc.returncode == 0, proc.stderr
    assert outcomes(tmp_path / "rendered") == outcomes(clean_run)
    assert {r["obs_mode"] for r in records_of(tmp_path / "rendered")} == {"rgb+segmentation"}


def test_killed_run_resumes_without_duplicates_or_losses(tmp_path, clean_run):
    # one worker, so that exactly one episode is recorded when it is killed
    cmd = [sys.executable, "-m", "ood_bench.cli", *map(str, run_cmd(tmp_path, "--run-name", "killed", "--workers", "1"))]
    env = {**os.environ, "PYTHONPATH": str(TESTS)}
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    records = tmp_path / "killed" / "records.jsonl"
    deadline = time.time() + 600
    while time.time() < deadline and not (records.exists() and records.read_text().count("\n") >= 1):
        time.sleep(0.2)
    os.kill(proc.pid, signal.SIGKILL)  # mid-run: one episode recorded, the next one half done
    proc.wait()
    assert len(records_of(tmp_path / "killed")) == 1
    resumed = ood_bench(*run_cmd(tmp_path, "--run-name", "killed"))
    assert resumed.returncode == 0, resumed.stderr
    assert "2 run now, 1 recorded before" in resumed.stdout
    # resumed without --workers: one worker a core for the oracle, no more than the 2 episodes left
    from ood_bench.run.runner import usable_cores

    assert json.loads((tmp_path / "killed" / "run.json").read_text())["sessions"][-1]["workers"] == min(usable_cores(), 2)
    ids = [r["episode_id"] for r in records_of(tmp_path / "killed")]
    assert sorted(ids) == sorted(SLICE) and len(ids) == len(set(ids))
    assert outcomes(tmp_path / "killed") == outcomes(clean_run)
    again = ood_bench(*run_cmd(tmp_path, "--run-name", "killed"))  # nothing left to do
    assert "0 run now, 3 recorded before" in again.stdout


def test_parallel_workers_give_the_same_records(tmp_path, clean_run):
    proc = ood_bench(*run_cmd(tmp_path, "--run-name", "parallel", "--workers", "2"))
    assert proc.returncode == 0, proc.stderr
    assert outcomes(tmp_path / "parallel") == outcomes(clean_run)


def test_killed_parallel_run_leaves_no_worker_behind(tmp_path):
    cmd = [sys.executable, "-m", "ood_bench.cli", *map(str, run_cmd(tmp_path, "--run-name", "orphans", "--workers", "2"))]
    proc = subprocess.Popen(cmd, env={**os.environ, "PYTHONPATH": str(TESTS)}, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    records = tmp_path / "orphans" / "records.jsonl"
    deadline = time.time() + 600
    while time.time() < deadline and not (records.exists() and records.read_text().strip()):
        time.sleep(0.2)
    workers = children(proc.pid)  # the two env workers (and multiprocessing's resource tracker)
    assert len(workers) >= 2
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    deadline = time.time() + 30
    while time.time() < deadline and any(running(pid) for pid in workers):
        time.sleep(0.2)
    left = [pid for pid in workers if running(pid)]
    for pid in left:
        os.kill(pid, signal.SIGKILL)
    assert not left, f"{len(left)} of {len(workers)} worker processes outlived the killed run"


def test_table_prints_the_expected_rows(clean_run):
    proc = ood_bench("table", "--results-dir", clean_run.parent, "--tables", "II,III,I")
    assert proc.returncode == 0, proc.stderr
    records = {r["episode_id"]: r for r in records_of(clean_run)}
    pear = "1.000" if records["single/pear/004"]["success"] else "0.000"
    row = next(line for line in proc.stdout.splitlines() if line.startswith("| Scripted"))
    assert f"{pear} [" in row and "n=1" in row
    assert "Table I" in proc.stdout or "in-domain" in proc.stdout.lower()


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_server(port, policy="scripted", policy_dir=None):
    env = {**os.environ, **({"OOD_BENCH_POLICY_DIR": str(policy_dir)} if policy_dir else {})}
    server = subprocess.Popen([sys.executable, "-m", "ood_bench.cli", "serve", "--policy", policy, "--port", str(port)],
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    assert f"serving {policy}" in server.stdout.readline()
    return server


def test_remote_policy_gives_the_same_records(tmp_path, clean_run):
    port = free_port()
    server = start_server(port)
    try:
        proc = ood_bench(*run_cmd(tmp_path, "--run-name", "remote", "--policy", f"remote://127.0.0.1:{port}"))
        assert proc.returncode == 0, proc.stderr
        assert outcomes(tmp_path / "remote") == outcomes(clean_run)
        for r in records_of(tmp_path / "remote"):  # the served policy's records, the address a field of its own
            assert (r["policy"], r["policy_display_name"], r["policy_address"]) == (
                "scripted", "Scripted oracle", f"remote://127.0.0.1:{port}")
    finally:
        server.kill()
        server.wait()


def test_two_policies_served_from_one_address_are_two_rows_matched_to_the_paper(tmp_path):
    from ood_bench.policies.registry import policy_dir

    # a stand-in served under a paper policy's name: the scripted oracle's config named openvla
    stand_in = tmp_path / "server-policies"
    stand_in.mkdir()
    config = (policy_dir() / "scripted.yaml").read_text().replace("name: scripted\n", "name: openvla\n", 1)
    (stand_in / "openvla.yaml").write_text(config)
    port, results = free_port(), tmp_path / "results"
    command = ["run", "--suite", "all", "--policy", f"remote://127.0.0.1:{port}", "--episodes", "single/pear/004",
               "--max-steps", "3", "--results-dir", results, "--quiet"]
    for policy, policy_dir_of_server in (("scripted", None), ("openvla", stand_in)):
        server = start_server(port, policy, policy_dir_of_server)
        try:
            first = ood_bench(*command)
            assert first.returncode == 0, first.stderr
            assert "1 run now, 0 recorded before" in first.stdout and f"{policy}__all__" in first.stdout
            again = ood_bench(*command)  # the same command resumes the served policy's run
            assert "0 run now, 1 recorded before" in again.stdout, again.stdout + again.stderr
        finally:
            server.kill()
            server.wait()
    assert sorted(p.name.split("__")[0] for p in results.iterdir()) == ["openvla", "scripted"]
    table = ood_bench("table", "--results-dir", results, "--tables", "II", "--compare-paper")
    assert table.returncode == 0, table.stderr
    rows = {line.split(" | ")[0].lstrip("| "): line for line in table.stdout.splitlines() if line.startswith("| ")}
    assert "(paper 0.194)" in rows["OpenVLA"] and "(paper" not in rows["Scripted oracle"]
    assert "remote://" not in table.stdout


def test_dropped_server_fails_the_remaining_episodes_not_the_run(tmp_path):
    port = free_port()
    server = start_server(port)
    # one worker: with two, the second episode can finish in the moment between the first record and the kill
    cmd = [sys.executable, "-m", "ood_bench.cli", *map(str, run_cmd(tmp_path, "--run-name", "dropped", "--workers", "1",
                                                                  "--policy", f"remote://127.0.0.1:{port}"))]
    run = subprocess.Popen(cmd, env={**os.environ, "PYTHONPATH": str(TESTS)}, stdout=subprocess.PIPE,
                           stderr=subprocess.PIPE, text=True)
    records = tmp_path / "dropped" / "records.jsonl"
    try:
        deadline = time.time() + 600
        while time.time() < deadline and not (records.exists() and records.read_text().count("\n") >= 1):
            time.sleep(0.2)
    finally:
        server.kill()  # the GPU box goes away mid-run
        server.wait()
    out, err = run.communicate(timeout=600)
    assert run.returncode == 0, err
    got = records_of(tmp_path / "dropped")
    assert [r["episode_id"] for r in got] == SLICE
    assert got[0]["error"] == ""
    for r in got[1:]:
        assert r["error"].startswith("policy:") and f"127.0.0.1:{port}" in r["error"], r["error"]
        assert r["success"] is False


def test_video_shows_every_step(tmp_path):
    import cv2

    proc = ood_bench("run", "--episodes", "single/pear/004", "--max-steps", "4", "--video", "--results-dir", tmp_path,
                     "--run-name", "video", "--quiet")
    assert proc.returncode == 0, proc.stderr
    video = tmp_path / "video" / "videos" / "single__pear__004.mp4"
    capture = cv2.VideoCapture(str(video))
    frames = []
    while True:
        ok, frame = capture.read()
        if not ok:
            break
        frames.append(frame)
    assert len(frames) == 5 and frames[0].shape == (512, 640, 3)  # the first observation and one per step
    fourcc = int(capture.get(cv2.CAP_PROP_FOURCC)).to_bytes(4, "little").decode()
    assert fourcc in ("avc1", "h264"), fourcc  # H.264: browsers play it (the report's episode browser)
    (record,) = records_of(tmp_path / "video")
    assert record["obs_mode"] == "rgb+segmentation"  # a video renders every step, even for the oracle


def test_preview_writes_the_first_frame(tmp_path):
    import cv2

    out = tmp_path / "pear.png"
    proc = ood_bench("preview", "single/pear/004", "--out", out)
    assert proc.returncode == 0, proc.stderr
    assert cv2.imread(str(out)).shape == (512, 640, 3)
