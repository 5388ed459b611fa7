"""Hub ids: a cached snapshot loads from disk; an uncached id that cannot be fetched fails in seconds."""

import time

import pytest

hub_constants = pytest.importorskip("huggingface_hub.constants")

from ood_bench.policies import PolicyUnavailable, make_policy  # noqa: E402
from ood_bench.policies.checkpoints import hub_snapshot  # noqa: E402


@pytest.fixture
def empty_hub(monkeypatch, tmp_path):
    """An empty Hugging Face cache and a hub endpoint nobody listens on (connection refused at once)."""
    cache = tmp_path / "hub"
    cache.mkdir()
    monkeypatch.setattr(hub_constants, "HF_HUB_CACHE", str(cache))
    monkeypatch.setattr(hub_constants, "HF_HUB_OFFLINE", False)
    monkeypatch.setattr(hub_constants, "ENDPOINT", "http://127.0.0.1:9")
    for name in ("HTTPS_PROXY", "https_proxy", "ALL_PROXY", "all_proxy"):
        monkeypatch.delenv(name, raising=False)
    return cache


def test_uncached_unreachable_checkpoint_fails_in_seconds_with_one_line(empty_hub):
    pytest.importorskip("transformers")
    started = time.perf_counter()
    with pytest.raises(PolicyUnavailable) as info:
        make_policy("openvla")
    assert time.perf_counter() - started < 10
    message = str(info.value)
    assert "'openvla/openvla-7b' is not cached" in message and "127.0.0.1 cannot be reached" in message
    assert "--checkpoint PATH" in message and str(empty_hub) in message and "\n" not in message


def test_offline_mode_fails_without_trying(empty_hub, monkeypatch):
    monkeypatch.setattr(hub_constants, "HF_HUB_OFFLINE", True)
    with pytest.raises(PolicyUnavailable, match="HF_HUB_OFFLINE is set.*--checkpoint PATH"):
        hub_snapshot("rail-berkeley/octo-base", label="Octo")


def test_a_cached_snapshot_is_loaded_from_disk(empty_hub):
    snapshot = empty_hub / "models--org--tiny" / "snapshots" / "0123abcd"
    snapshot.mkdir(parents=True)
    (snapshot / "config.json").write_text("{}")
    (empty_hub / "models--org--tiny" / "refs").mkdir()
    (empty_hub / "models--org--tiny" / "refs" / "main").write_text("0123abcd")
    assert hub_snapshot("org/tiny", label="OpenVLA") == str(snapshot)
