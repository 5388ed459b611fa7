"""The remote policy: wire format, equality with local actions, errors, timeouts, dropped servers."""

import select
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from policy_testkit import CountingPolicy, observation, running_server

from ood_bench.policies import PolicyConnectionError, PolicyError, PolicyTimeout, PolicyUnavailable, make_policy
from ood_bench.policies.registry import POLICY_DIR_ENV
from ood_bench.policies.serving import wire
from ood_bench.policies.serving.client import RemotePolicy, parse_remote_uri

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]


def _episode(policy, reds, instruction="pick coke can"):
    policy.reset(instruction)
    return np.stack([policy.act(observation(red, step, instruction)) for step, red in enumerate(reds)])


# --- wire format -----------------------------------------------------------------------------


def test_wire_round_trips_nested_arrays_and_scalars():
    message = {
        "rgb": np.arange(24, dtype=np.uint8).reshape(2, 4, 3),
        "state": {
            "pose": np.linspace(0, 1, 7, dtype=np.float32),
            "flags": np.array([True, False]),
            "grasped": np.bool_(True),
            "height": np.float32(0.87),
            "count": np.int64(-3),
            "matrix": np.eye(3)[:, ::2],  # not contiguous
            "zero_d": np.array(5.5),
            "nested": [np.zeros((0, 3), dtype=np.int16), {"deeper": np.ones(2, dtype=">f8")}],
        },
        "instruction": "pick coke can",
        "step": 3,
        "none": None,
    }
    back = wire.unpack(wire.pack(message))
    assert back["instruction"] == "pick coke can" and back["step"] == 3 and back["none"] is None
    np.testing.assert_array_equal(back["rgb"], message["rgb"])
    assert back["rgb"].dtype == np.uint8 and back["rgb"].flags.writeable
    state = back["state"]
    assert state["pose"].dtype == np.float32 and np.array_equal(state["pose"], message["state"]["pose"])
    assert state["flags"].tolist() == [True, False]
    assert isinstance(state["grasped"], np.bool_) and state["grasped"]
    assert isinstance(state["height"], np.float32) and state["height"] == np.float32(0.87)
    assert isinstance(state["count"], np.int64) and state["count"] == -3
    np.testing.assert_array_equal(state["matrix"], np.eye(3)[:, ::2])
    assert state["zero_d"].shape == () and state["zero_d"] == 5.5
    assert state["nested"][0].shape == (0, 3) and state["nested"][0].dtype == np.int16
    assert state["nested"][1]["deeper"].dtype == np.dtype(">f8")


def test_wire_refuses_object_arrays_and_unknown_types():
    with pytest.raises(TypeError, match="object arrays"):
        wire.pack({"x": np.array([object()])})
    with pytest.raises(TypeError, match="cannot encode"):
        wire.pack({"x": {1, 2}})


def test_parse_remote_uri():
    assert parse_remote_uri("remote://gpu-box:9000") == ("gpu-box", 9000)
    assert parse_remote_uri("remote://gpu-box") == ("gpu-box", 8765)
    assert parse_remote_uri("remote://[::1]:9000") == ("::1", 9000)
    with pytest.raises(PolicyError):
        parse_remote_uri("http://gpu-box:9000")


# --- served policies -------------------------------------------------------------------------


def test_remote_actions_equal_local_ones():
    reds = [255, 0, 51, 102, 204]
    local = _episode(CountingPolicy({"gripper": -1.0}), reds)
    with running_server(CountingPolicy({"gripper": -1.0})) as server:
        remote = make_policy(f"remote://127.0.0.1:{server.port}", timeout_s=10)
        assert isinstance(remote, RemotePolicy)
        np.testing.assert_array_equal(_episode(remote, reds), local)
        assert remote.describe()["config"]["gripper"] == -1.0
        remote.close()


def test_termination_is_forwarded():
    with running_server(CountingPolicy({"terminate_after": 2})) as server:
        remote = RemotePolicy(server.uri)
        remote.reset("pick coke can")
        remote.act(observation(0, 0))
        assert not remote.should_terminate()
        remote.act(observation(0, 1))
        assert remote.should_terminate()
        remote.reset("pick coke can")
        assert not remote.should_terminate()
        remote.close()


def test_each_connection_has_its_own_episode_state():
    with running_server(CountingPolicy()) as server:
        first, second = RemotePolicy(server.uri), RemotePolicy(server.uri)
        first.reset("pick coke can")
        second.reset("pick pear")
        counts = []
        for step in range(3):
            counts.append((first.act(observation(0, step))[1], second.act(observation(0, step, "pick pear"))[1]))
        assert counts == [(1, 1), (2, 2), (3, 3)]
        assert second.act(observation(0, 3, "pick pear"))[2] == len("pick pear")
        first.close()
        second.close()


def test_server_serves_a_policy_built_from_its_config(tmp_path, monkeypatch):
    monkeypatch.setenv(POLICY_DIR_ENV, str(tmp_path))
    (tmp_path / "counting.yaml").write_text(
        "name: counting\ndisplay_name: Counting\nadapter: policy_testkit:CountingPolicy\n"
        "checkpoint: null\ngripper: 0.25\n"
        "protocol: {sim_freq: 501}\n"  # a deviation from the benchmark's protocol
    )
    with running_server(make_policy("counting", gripper=0.75)) as server:
        remote = RemotePolicy(server.uri)
        assert _episode(remote, [0])[0, 6] == 0.75
        # the client describes the served policy (the runner records and tables it under that name) and where
        # it is served from; the served policy's protocol reaches the client, which the runner applies to the env
        described = remote.describe()
        assert (described["name"], described["display_name"], described["address"]) == ("counting", "Counting",
                                                                                      server.uri)
        assert described["config"]["gripper"] == 0.75 and described["class"].endswith(":CountingPolicy")
        assert described["protocol"] == {"sim_freq": 501, "control_freq": 3, "max_episode_steps": 80}
        remote.close()


def test_server_side_errors_are_raised_client_side_and_the_connection_survives():
    with running_server(CountingPolicy()) as server:
        remote = RemotePolicy(server.uri)
        remote.reset("please fail")
        with pytest.raises(PolicyError, match="ValueError: asked to fail"):
            remote.act(observation(0, 0, "please fail"))
        assert _episode(remote, [0, 0])[-1, 1] == 2
        remote.close()


def test_policy_error_subclasses_keep_their_class():
    class Unavailable(CountingPolicy):
        def act(self, observation):
            raise PolicyUnavailable("weights missing: pass --checkpoint PATH")

    with running_server(Unavailable()) as server:
        remote = RemotePolicy(server.uri)
        remote.reset("pick coke can")
        with pytest.raises(PolicyUnavailable, match="weights missing"):
            remote.act(observation(0, 0))
        remote.close()


def test_a_slow_answer_raises_timeout_quickly_and_reset_reconnects():
    with running_server(CountingPolicy({"sleep_s": 1.0})) as server:
        remote = RemotePolicy(server.uri, timeout_s=0.2)
        remote.reset("sleep then act")
        start = time.monotonic()
        with pytest.raises(PolicyTimeout, match=f"127.0.0.1:{server.port}"):
            remote.act(observation(0, 0, "sleep then act"))
        assert time.monotonic() - start < 0.9
        with pytest.raises(PolicyConnectionError, match="reset"):
            remote.act(observation(0, 1, "sleep then act"))
        assert _episode(remote, [0, 0])[-1, 1] == 2  # reset() connected again, fresh state
        remote.close()


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_refused_connection_raises_connection_error():
    port = _free_port()
    start = time.monotonic()
    with pytest.raises(PolicyConnectionError, match=f"127.0.0.1:{port}") as info:
        RemotePolicy(f"remote://127.0.0.1:{port}", connect_timeout_s=2)
    assert time.monotonic() - start < 2.0
    assert "\n" not in str(info.value)


SERVER_SCRIPT = """
import sys
sys.path[:0] = [{repo!r}, {here!r}]
from ood_bench.policies.serving.server import serve
from policy_testkit import CountingPolicy
serve(CountingPolicy({{"sleep_s": 30.0}}), "127.0.0.1", 0, on_ready=lambda s: print(s.port, flush=True))
"""


@pytest.fixture
def server_process():
    script = SERVER_SCRIPT.format(repo=str(REPO), here=str(HERE))
    process = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    try:
        ready, _, _ = select.select([process.stdout], [], [], 30)
        assert ready, "the server process did not start"
        yield process, int(process.stdout.readline())
    finally:
        process.kill()
        process.wait(timeout=10)


def test_killing_the_server_mid_episode_raises_connection_error(server_process):
    process, port = server_process
    remote = RemotePolicy(f"remote://127.0.0.1:{port}", timeout_s=60)
    remote.reset("pick coke can")
    assert remote.act(observation(0, 0))[1] == 1

    # the server dies while it is computing an action (it sleeps 30 s on "sleep" instructions)
    killer = threading.Timer(0.3, process.kill)
    killer.start()
    start = time.monotonic()
    with pytest.raises(PolicyConnectionError, match=f"lost connection to remote policy at 127.0.0.1:{port}"):
        remote.act(observation(0, 1, "sleep now"))
    assert time.monotonic() - start < 10  # neither the 30 s sleep nor the 60 s timeout
    killer.join()
    process.wait(timeout=10)
    with pytest.raises(PolicyConnectionError, match="cannot connect"):
        remote.reset("pick coke can")  # reset() tries to reconnect, but nothing listens there any more
