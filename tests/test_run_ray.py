"""`ood-bench run --executor ray` on a local Ray instance with 2 CPUs: the records of a serial run, resumed
after a killed driver, failures isolated as with --workers, and the policy served by an actor that batches."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest
from cliutil import TESTS, one_line_error, ood_bench
from runkit import SLICE, outcomes, records_of, run_cmd

from ood_bench.benchmark.records import frame_path, video_path

ray = pytest.importorskip("ray", reason="the Ray executor needs ray (pip install 'ood-bench[ray]')")
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def ray_address():
    """A local Ray instance with 2 CPUs, owned by this test process (the runs join it with --ray-address), so
    that killing a run's driver leaves the instance up, and shutting it down here leaves nothing behind."""
    saved = os.environ.get("PYTHONPATH")
    os.environ["PYTHONPATH"] = os.pathsep.join(p for p in (str(TESTS), saved) if p)  # the actors' imports
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    ray.init(num_cpus=2, object_store_memory=256 * 2**20, include_dashboard=False, log_to_driver=False)
    try:
        yield ray.get_runtime_context().gcs_address
    finally:
        ray.shutdown()
        if saved is None:
            os.environ.pop("PYTHONPATH", None)
        else:
            os.environ["PYTHONPATH"] = saved


def ray_cmd(results, address, *extra):
    return run_cmd(results, "--executor", "ray", "--ray-address", address, *extra)


def test_ray_gives_the_records_of_a_serial_run(tmp_path, clean_run, ray_address):
    proc = ood_bench(*ray_cmd(tmp_path, ray_address, "--run-name", "ray"))
    assert proc.returncode == 0, proc.stderr
    assert outcomes(tmp_path / "ray") == outcomes(clean_run)
    assert "3 run now, 0 recorded before, 0 errors" in proc.stdout
    for episode_id in SLICE:  # the first frames, rendered in the actors, are back in the run folder
        assert frame_path(tmp_path / "ray", episode_id).read_bytes() == frame_path(clean_run, episode_id).read_bytes()
    (session,) = json.loads((tmp_path / "ray" / "run.json").read_text())["sessions"]
    assert (session["executor"], session["workers"], session["episodes"]) == ("ray", 2, 3)


def test_a_killed_ray_run_resumes_without_duplicates_or_losses(tmp_path, clean_run, ray_address):
    cmd = [sys.executable, "-m", "ood_bench.cli", *map(str, ray_cmd(tmp_path, ray_address, "--run-name", "killed",
                                                                    "--workers", "1"))]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    records = tmp_path / "killed" / "records.jsonl"
    deadline = time.time() + 600
    while time.time() < deadline and not (records.exists() and records.read_text().count("\n") >= 1):
        time.sleep(0.2)
    os.kill(proc.pid, signal.SIGKILL)  # the driver dies mid-run; its actors go with it, the Ray instance stays
    proc.wait()
    assert len(records_of(tmp_path / "killed")) == 1
    resumed = ood_bench(*ray_cmd(tmp_path, ray_address, "--run-name", "killed"))
    assert resumed.returncode == 0, resumed.stderr
    assert "2 run now, 1 recorded before" in resumed.stdout
    ids = [r["episode_id"] for r in records_of(tmp_path / "killed")]
    assert sorted(ids) == sorted(SLICE) and len(ids) == len(set(ids))
    assert outcomes(tmp_path / "killed") == outcomes(clean_run)


def test_a_failing_policy_fails_its_episodes_and_the_ray_run_goes_on(tmp_path, ray_address):
    policies = tmp_path / "policies"
    policies.mkdir()
    (policies / "raising.yaml").write_text("name: raising\ndisplay_name: Raising\nadapter: 'faulty_policies:RaisingPolicy'\n"
                                          "checkpoint: null\n")
    proc = ood_bench("run", "--policy", "raising", "--suite", "single", "--limit", "2", "--max-steps", "4",
                     "--executor", "ray", "--ray-address", ray_address, "--results-dir", tmp_path, "--quiet",
                     "--video", env={"OOD_BENCH_POLICY_DIR": str(policies)})
    assert proc.returncode == 0, proc.stderr
    (run,) = [p for p in tmp_path.iterdir() if p.name.startswith("raising__")]
    got = records_of(run)
    assert len(got) == 2
    for record in got:
        assert record["error"] == "policy: RuntimeError: model exploded" and record["steps"] == 2
        # the actors' media are back in the run folder: the first frame, and the video up to the failure
        assert frame_path(run, record["episode_id"]).stat().st_size > 1000
        assert video_path(run, record["episode_id"]).stat().st_size > 1000


def test_the_policy_served_by_a_ray_actor_gives_the_same_records(tmp_path, clean_run, ray_address):
    episode = SLICE[0]
    proc = ood_bench("run", "--suite", "all", "--episodes", episode, "--executor", "ray", "--ray-address", ray_address,
                     "--serve-policy", "--policy-gpus", "0", "--policy-cpus", "0", "--results-dir", tmp_path,
                     "--run-name", "served", "--quiet")
    assert proc.returncode == 0, proc.stderr
    (record,) = records_of(tmp_path / "served")
    assert record["policy"] == "scripted" and record["obs_mode"] == "state_dict"
    assert [o for o in outcomes(tmp_path / "served")] == [o for o in outcomes(clean_run) if o[0] == episode]


def test_env_actors_reach_a_token_protected_server_with_the_drivers_token(tmp_path, clean_run, ray_address):
    """The driver's $OOD_BENCH_TOKEN goes to the env actors, whose processes (started by the Ray instance, as
    on other nodes) do not have the driver's environment."""
    token = "ray-run-token"
    server = subprocess.Popen([sys.executable, "-m", "ood_bench.cli", "serve", "--policy", "scripted", "--port", "0"],
                              stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                              env={**os.environ, "OOD_BENCH_TOKEN": token})
    try:
        line = server.stdout.readline()
        assert "token required" in line, line
        uri = line.split()[-1]
        episode = SLICE[0]
        proc = ood_bench("run", "--suite", "all", "--episodes", episode, "--policy", uri, "--executor", "ray",
                         "--ray-address", ray_address, "--results-dir", tmp_path, "--run-name", "remote", "--quiet",
                         env={"OOD_BENCH_TOKEN": token})
        assert proc.returncode == 0, proc.stderr
        (record,) = records_of(tmp_path / "remote")
        assert record["error"] == "" and record["policy_address"] == uri
        assert outcomes(tmp_path / "remote") == [o for o in outcomes(clean_run) if o[0] == episode]
    finally:
        server.kill()
        server.wait()


def test_ray_options_without_the_ray_executor_are_bad_input(tmp_path):
    from cliutil import one_line_error

    line = one_line_error(ood_bench(*run_cmd(tmp_path, "--serve-policy", "--cpus-per-env", "2")))
    assert "--cpus-per-env, --serve-policy: only with --executor ray" in line
    line = one_line_error(ood_bench(*run_cmd(tmp_path, "--executor", "ray", "--max-batch", "4")))
    assert "--max-batch: only with --serve-policy" in line
    assert not any(tmp_path.iterdir())  # refused before anything ran


def test_a_policy_that_breaks_its_interface_stops_a_ray_run_with_one_line(tmp_path, ray_address):
    """A SimplerEnv-style class returning an action dict without world_vector, in a Ray actor: the run stops as it
    does with --workers (one line, exit 2), and its episode gets no record."""
    sys.path.insert(0, str(TESTS / "policies"))
    from byo_files import BROKEN, write

    broken = write(tmp_path / "lab", BROKEN, "broken.py")
    proc = ood_bench("run", "--policy", f"{broken}:NoWorldVector", "--suite", "ood", "--limit", "1", "--max-steps", "2",
                     "--executor", "ray", "--ray-address", ray_address, "--workers", "1", "--results-dir",
                     tmp_path / "results", "--quiet")
    assert "without 'world_vector'" in one_line_error(proc)
    assert not [p for p in (tmp_path / "results").glob("*/records.jsonl") if p.read_text().strip()]
