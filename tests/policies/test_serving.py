"""`ood-bench serve`: the shared token, malformed messages, and batching concurrent connections."""

import os
import signal
import subprocess
import sys
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest
from policy_testkit import BatchingCountingPolicy, CountingPolicy, concurrent_episodes, observation, running_server
from websockets.sync.client import connect

from ood_bench.policies import PolicyConnectionError, PolicyError
from ood_bench.policies.batching import Batcher
from ood_bench.policies.serving import wire
from ood_bench.policies.serving.client import TOKEN_ENV, RemotePolicy
from ood_bench.policies.serving.server import PolicyServer, is_loopback

TOKEN = "s3cret-token"
HERE = Path(__file__).resolve().parent


# --- the token ---------------------------------------------------------------------------------


@pytest.mark.parametrize("given, says", [(None, "no token"), ("wrong-token", "wrong token")])
def test_a_client_without_the_token_is_refused_before_any_model_call(given, says, monkeypatch):
    monkeypatch.delenv(TOKEN_ENV, raising=False)
    policy = BatchingCountingPolicy()
    with running_server(policy, token=TOKEN) as server:
        with pytest.raises(PolicyConnectionError, match=f"refused the connection: {says}") as info:
            RemotePolicy(server.uri, token=given, connect_timeout_s=5)
        assert "\n" not in str(info.value)
        assert policy.calls == {"batches": [], "forks": 0, "infer": 0}  # nothing was forked or called
        client = RemotePolicy(server.uri, token=TOKEN)
        client.reset("pick coke can")
        assert client.act(observation(255, 0))[1] == 1
        client.close()
        assert policy.calls["forks"] == 1


def test_the_client_sends_the_token_from_the_environment(monkeypatch):
    monkeypatch.setenv(TOKEN_ENV, TOKEN)
    with running_server(CountingPolicy(), token=TOKEN) as server:
        client = RemotePolicy(server.uri)
        client.reset("pick coke can")
        assert client.act(observation(0, 0))[1] == 1
        twin = client.fork()  # forks connect with the same token
        twin.reset("pick coke can")
        twin.close()
        client.close()


def test_loopback_addresses():
    assert is_loopback("127.0.0.1") and is_loopback("::1") and is_loopback("localhost") and is_loopback("127.0.0.5")
    assert not is_loopback("0.0.0.0") and not is_loopback("::") and not is_loopback("")
    assert not is_loopback("10.1.2.3") and not is_loopback("192.168.0.7")


def test_serving_off_loopback_needs_a_token_or_insecure():
    with pytest.raises(PolicyError, match="not loopback.*--token.*--insecure"):
        PolicyServer(CountingPolicy(), "0.0.0.0", 0)
    for options in ({"token": TOKEN}, {"insecure": True}):
        server = PolicyServer(CountingPolicy(), "0.0.0.0", 0, **options)
        server.shutdown()


def test_cli_refuses_off_loopback_without_a_token_before_loading_the_model(monkeypatch):
    monkeypatch.delenv(TOKEN_ENV, raising=False)
    proc = subprocess.run([sys.executable, "-m", "ood_bench.cli", "serve", "--policy", "scripted", "--host", "0.0.0.0",
                           "--port", "0"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "needs a shared token" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


@contextmanager
def cli_server(tmp_path, adapter, *args, token_env=None):
    """`ood-bench serve --port 0 ARGS` in a subprocess serving a policy_testkit class (``adapter``), with
    $OOD_BENCH_TOKEN = ``token_env``; yields (process, the line it printed when ready, its URI); stopped with
    Ctrl-C's signal afterwards."""
    (tmp_path / "toy.yaml").write_text(f"name: toy\ndisplay_name: Toy\nadapter: 'policy_testkit:{adapter}'\n"
                                       "checkpoint: null\n")
    env = {k: v for k, v in os.environ.items() if k != TOKEN_ENV}
    env.update(OOD_BENCH_POLICY_DIR=str(tmp_path), PYTHONPATH=os.pathsep.join([str(HERE), env.get("PYTHONPATH", "")]))
    if token_env is not None:
        env[TOKEN_ENV] = token_env
    # a child inherits an ignored SIGINT (a shell script's background job runs these tests so): start the server
    # with Python's own Ctrl-C handling here, which exec resets to the default, so the SIGINT below stops it
    ignored = signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    if ignored:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        proc = subprocess.Popen([sys.executable, "-m", "ood_bench.cli", "serve", "--policy", "toy", "--port", "0",
                                 *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    finally:
        if ignored:
            signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        line = proc.stdout.readline()
        assert "remote://" in line, proc.stderr.read() if proc.poll() is not None else line
        yield proc, line, line.split()[-1]
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=60)
        except subprocess.TimeoutExpired:
            proc.kill()  # a server that ignored Ctrl-C must not outlive the test
            raise


def test_cli_serve_takes_the_token_from_the_environment_and_refuses_clients_without_it(tmp_path, monkeypatch):
    monkeypatch.delenv(TOKEN_ENV, raising=False)
    with cli_server(tmp_path, "CountingPolicy", "--max-batch", "4", token_env=TOKEN) as (proc, line, uri):
        assert "(token required; one request at a time: the policy has no batched call)" in line
        with pytest.raises(PolicyConnectionError, match="refused the connection: no token"):
            RemotePolicy(uri, connect_timeout_s=5)
        monkeypatch.setenv(TOKEN_ENV, TOKEN)  # the client reads it too
        client = RemotePolicy(uri)
        client.reset("pick coke can")
        assert client.act(observation(0, 0))[1] == 1
        client.close()
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert "stopped: answered 1 act requests one at a time" in out


def test_cli_serve_insecure_serves_every_interface_without_a_token(tmp_path, monkeypatch):
    monkeypatch.delenv(TOKEN_ENV, raising=False)
    with cli_server(tmp_path, "BatchingCountingPolicy", "--host", "0.0.0.0", "--insecure", "--max-batch", "2",
                    "--max-wait-ms", "1") as (proc, line, uri):
        assert "(no token (--insecure): open to anyone; batching up to 2 requests, waiting at most 1 ms" in line
        assert uri.startswith("remote://0.0.0.0:")
        client = RemotePolicy(uri.replace("0.0.0.0", "127.0.0.1"))
        client.reset("pick coke can")
        assert client.act(observation(0, 0))[1] == 1
        client.close()
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=60)
    assert "stopped: answered 1 act requests in 1 forward passes: 1 of 1 request" in out


# --- malformed messages ------------------------------------------------------------------------

MALFORMED = [
    "a text frame",
    b"\xc1\xff not msgpack",
    wire.pack([1, 2, 3]),
    wire.pack(42),
    wire.pack({"id": 1}),
    wire.pack({"id": 2, "op": "launch"}),
    wire.pack({"id": 3, "op": "act"}),
    wire.pack({"id": 4, "op": "act", "args": [1, 2]}),
    wire.pack({"id": 5, "op": "act", "args": {"observation": {"instruction": "pick coke can"}}}),
    wire.pack({"id": 6, "op": "act", "args": {"observation": {"rgb": np.zeros((2, 2), np.float32)}}}),
    wire.pack({"id": 7, "op": "reset", "args": {}}),
    wire.pack({"id": 8, "op": ["act"], "args": {}}),
]


@pytest.mark.parametrize("max_batch", [1, 4])
def test_malformed_messages_get_an_error_reply_and_the_server_stays_up(max_batch):
    with running_server(BatchingCountingPolicy(), max_batch=max_batch, token=TOKEN) as server:
        headers = {"Authorization": f"Bearer {TOKEN}"}
        with connect(f"ws://127.0.0.1:{server.port}", additional_headers=headers, max_size=2**26) as ws:
            for message in MALFORMED:
                ws.send(message)
                reply = wire.unpack(ws.recv(timeout=10))
                assert reply["ok"] is False and reply["error"]["message"], message
            ws.send(wire.request(99, "hello", protocol=wire.PROTOCOL_VERSION))
            reply = wire.unpack(ws.recv(timeout=10))
            assert reply["ok"] and reply["id"] == 99 and reply["result"]["protocol"] == wire.PROTOCOL_VERSION
        client = RemotePolicy(server.uri, token=TOKEN)  # and serves a new client as before
        client.reset("pick coke can")
        assert client.act(observation(0, 0))[1] == 1
        client.close()


# --- batching ----------------------------------------------------------------------------------


def test_batched_serving_gives_each_connection_its_own_episode_and_the_unbatched_actions():
    instructions = ["pick coke can", "pick pear", "pick mustard bottle", "pick tomato soup can"]
    with running_server(BatchingCountingPolicy(), token=TOKEN) as server:
        unbatched, _ = concurrent_episodes(server.uri, instructions, TOKEN)
        assert server.batch_sizes == {}
    policy = BatchingCountingPolicy()
    with running_server(policy, token=TOKEN, max_batch=4, max_wait_ms=2000) as server:
        batched, _ = concurrent_episodes(server.uri, instructions, TOKEN)
        sizes = server.batch_sizes
    for i, instruction in enumerate(instructions):
        np.testing.assert_array_equal(batched[i], unbatched[i])
        assert batched[i][:, 1].tolist() == [1, 2, 3, 4, 5] and batched[i][0, 2] == len(instruction)
    # every client in before the deadline: full batches, no waiting for the 2 s
    assert sizes == {4: 5} and policy.calls["infer"] == 20


def test_a_failing_request_fails_alone_in_its_batch():
    instructions = ["pick coke can", "please fail", "pick pear"]
    with running_server(BatchingCountingPolicy(), token=TOKEN, max_batch=3, max_wait_ms=2000) as server:
        actions, errors = concurrent_episodes(server.uri, instructions, TOKEN, steps=2)
    assert set(errors) == {1} and "ValueError: asked to fail" in errors[1]
    assert actions[0].shape == (2, 7) and actions[2].shape == (2, 7) and actions[1] is None


def test_batcher_waits_at_most_max_wait_for_more_requests():
    seen = []
    batcher = Batcher(lambda requests: seen.append(len(requests)) or requests, max_batch=8, max_wait_s=0.05,
                      streams=lambda: 8)
    try:
        assert batcher.submit("alone") == "alone"  # one request, nobody else: out after the 50 ms
        assert seen == [1]
    finally:
        batcher.close()
    with pytest.raises(PolicyError, match="shutting down"):
        batcher.submit("late")
