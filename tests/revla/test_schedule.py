"""The reversal schedule (paper Sec. IV-B): alpha at the step boundaries, flip, and the in-place merge of a model
that trains (frozen encoders, each merge from the original weights, a Hugging Face Trainer callback).

torch only (no timm): the model here is a stand-in with OpenVLA's module names. test_merge.py and the .venv-openvla
run check the controller on the tiny dinosiglip model against `ood-bench revla merge`."""

from fractions import Fraction

import pytest

from ood_bench.revla.errors import RevlaError
from ood_bench.revla.schedule import PAPER, ReversalSchedule


def test_gradual_gives_the_paper_s_alphas_at_the_step_boundaries():
    schedule = ReversalSchedule("gradual", PAPER["total_steps"], PAPER["interval"])  # N = 100K, n = 10K, k = 10
    assert schedule.stages == 10
    boundaries = schedule.boundaries()
    assert [s for s, _ in boundaries] == list(range(0, 100_001, 10_000))
    assert [a for _, a in boundaries] == [float(Fraction(i, 10)) for i in range(11)]
    assert boundaries[-1] == (100_000, 1.0) and boundaries[0] == (0, 0.0)
    for i in range(10):  # constant within a stage, up by exactly 1/k at its end
        start = i * 10_000
        assert schedule(start) == schedule(start + 9_999) == i / 10
        assert schedule(start + 10_000) == (i + 1) / 10
    assert schedule(99_999) == 0.9 and schedule(100_000) == 1.0 and schedule(10**9) == 1.0


@pytest.mark.parametrize("total, interval", [(12, 4), (7, 1), (30, 30)])
def test_gradual_ends_at_exactly_one_after_n_for_any_k(total, interval):
    schedule = ReversalSchedule("gradual", total, interval)
    k = total // interval
    alphas = [schedule(step) for step in range(total + 3)]
    assert alphas[:interval] == [0.0] * interval
    assert alphas[total - 1] == (k - 1) / k and alphas[total] == 1.0 and alphas[-1] == 1.0
    assert sorted(set(alphas)) == [i / k for i in range(k)] + [1.0]
    assert all(b >= a for a, b in zip(alphas, alphas[1:]))


def test_flip_is_one_from_step_zero():
    flip = ReversalSchedule("flip")
    assert flip(0) == 1.0 and flip(1) == 1.0 and flip(250_000) == 1.0
    assert flip.boundaries() == [(0, 1.0)]


def test_bad_schedules_are_refused():
    with pytest.raises(RevlaError, match="not a multiple"):
        ReversalSchedule("gradual", 100, 30)
    with pytest.raises(RevlaError, match="unknown reversal mode"):
        ReversalSchedule("sudden")
    with pytest.raises(RevlaError, match="positive integer"):
        ReversalSchedule("gradual", 0, 1)
    with pytest.raises(RevlaError, match="step must be an integer >= 0"):
        ReversalSchedule()(-1)


def test_schedule_command(capsys):
    from revlakit import run_cli

    status, out, _ = run_cli(capsys, "revla", "schedule", "--total-steps", "40", "--interval", "10")
    assert status == 0 and out.split() == ["step", "alpha", "0", "0", "10", "0.25", "20", "0.5", "30", "0.75", "40", "1"]
    status, _, err = run_cli(capsys, "revla", "schedule", "--total-steps", "40", "--interval", "15")
    assert status == 2 and len(err.strip().splitlines()) == 1


# --- the controller, on a stand-in with OpenVLA's names --------------------------------------------------------

torch = pytest.importorskip("torch")


class _LayerScale(torch.nn.Module):
    def __init__(self, width):
        super().__init__()
        self.scale_factor = torch.nn.Parameter(torch.ones(width))  # OpenVLA's name for timm's gamma


class _Encoder(torch.nn.Module):
    def __init__(self, width, seed):
        super().__init__()
        torch.manual_seed(seed)
        self.proj = torch.nn.Linear(3, width)
        self.ls1 = _LayerScale(width)


class _Backbone(torch.nn.Module):
    def __init__(self):
        super().__init__()
        self.featurizer, self.fused_featurizer = _Encoder(4, 0), _Encoder(5, 1)


class _VLA(torch.nn.Module):
    def __init__(self):
        super().__init__()
        self.vision_backbone = _Backbone()
        self.projector = torch.nn.Linear(9, 2)


def _pretrained(model):
    """timm-named weights of the same shapes, different values (LayerScale as gamma)."""
    out = {}
    for role, name in (("dino", "featurizer"), ("siglip", "fused_featurizer")):
        encoder = getattr(model.vision_backbone, name)
        out[role] = {k.replace("scale_factor", "gamma"): torch.randn_like(v) for k, v in encoder.state_dict().items()}
    return out


def _encoder_state(model, name):
    return {k: v.clone() for k, v in getattr(model.vision_backbone, name).state_dict().items()}


def test_the_controller_merges_in_place_from_the_original_weights_and_freezes():
    from ood_bench.revla.schedule import ReversalController

    model = _VLA()
    original = {n: _encoder_state(model, n) for n in ("featurizer", "fused_featurizer")}
    pretrained = _pretrained(model)
    controller = ReversalController(model, pretrained, ReversalSchedule("gradual", 40, 10), backbones="ds")
    assert not any(p.requires_grad for p in model.vision_backbone.parameters())  # the paper: vision backbone frozen
    assert all(p.requires_grad for p in model.projector.parameters())
    seen = []
    for step in range(45):
        seen.append(controller.step(step))
        alpha = seen[-1]
        for role, name in (("dino", "featurizer"), ("siglip", "fused_featurizer")):
            now = _encoder_state(model, name)
            for key, value in now.items():
                expected = (1 - alpha) * original[name][key] + alpha * pretrained[role][key.replace("scale_factor", "gamma")]
                torch.testing.assert_close(value, expected, rtol=0, atol=1e-6)
    assert seen[0] == 0.0 and seen[10] == 0.25 and seen[39] == 0.75 and seen[40] == 1.0
    assert controller.history == [(0, 0.0), (10, 0.25), (20, 0.5), (30, 0.75), (40, 1.0)]  # a merge per stage only
    for name in ("featurizer", "fused_featurizer"):  # alpha 1: the pretrained tensors themselves
        role = "dino" if name == "featurizer" else "siglip"
        for key, value in _encoder_state(model, name).items():
            assert torch.equal(value, pretrained[role][key.replace("scale_factor", "gamma")])


def test_d_flip_reverts_dinov2_at_step_zero_and_freezes_only_what_is_asked():
    from ood_bench.revla.schedule import ReversalController

    model = _VLA()
    siglip = _encoder_state(model, "fused_featurizer")
    pretrained = _pretrained(model)
    controller = ReversalController(model, pretrained, ReversalSchedule("flip"), backbones="d", freeze="reverted")
    assert controller.step(0) == 1.0
    for key, value in _encoder_state(model, "featurizer").items():
        assert torch.equal(value, pretrained["dino"][key.replace("scale_factor", "gamma")])
    assert all(torch.equal(v, siglip[k]) for k, v in _encoder_state(model, "fused_featurizer").items())
    assert not any(p.requires_grad for p in model.vision_backbone.featurizer.parameters())
    assert all(p.requires_grad for p in model.vision_backbone.fused_featurizer.parameters())


def test_a_wrapped_model_is_found_and_mismatches_and_resumes_are_refused():
    from ood_bench.revla.schedule import ReversalController

    class Wrapper(torch.nn.Module):  # DDP / PEFT put the model one level down
        def __init__(self, inner):
            super().__init__()
            self.module = inner

    model = _VLA()
    pretrained = _pretrained(model)
    controller = ReversalController(Wrapper(model), pretrained, ReversalSchedule("gradual", 20, 10))
    assert controller.step(0) == 0.0 and controller.step(10) == 0.5
    wrong = _pretrained(_VLA())
    wrong["dino"]["blocks.9.extra"] = torch.zeros(1)
    with pytest.raises(RevlaError, match="blocks.9.extra"):
        ReversalController(_VLA(), wrong, ReversalSchedule())
    resumed = ReversalController(_VLA(), pretrained, ReversalSchedule("gradual", 20, 10))
    with pytest.raises(RevlaError, match="pass source="):
        resumed.step(15)  # alpha 0.5 on weights that may already be merged
    model = _VLA()
    source = {"dino": {k.replace("scale_factor", "gamma"): v for k, v in _encoder_state(model, "featurizer").items()},
              "siglip": {k.replace("scale_factor", "gamma"): v for k, v in _encoder_state(model, "fused_featurizer").items()}}
    with torch.no_grad():
        model.vision_backbone.featurizer.proj.weight.add_(1.0)  # as if merged before the restart
    resumed = ReversalController(model, pretrained, ReversalSchedule("gradual", 20, 10), source=source)
    assert resumed.step(15) == 0.5
    expected = 0.5 * source["dino"]["proj.weight"] + 0.5 * pretrained["dino"]["proj.weight"]
    torch.testing.assert_close(model.vision_backbone.featurizer.proj.weight, expected, rtol=0, atol=1e-6)


def test_trainer_callback_follows_the_global_step():
    pytest.importorskip("transformers")
    from types import SimpleNamespace

    from ood_bench.revla.schedule import ReversalController, trainer_callback

    model = _VLA()
    controller = ReversalController(model, _pretrained(model), ReversalSchedule("gradual", 20, 10))
    callback = trainer_callback(controller)
    from transformers import TrainerCallback

    assert isinstance(callback, TrainerCallback)
    for step in (0, 5, 10, 19, 20):
        callback.on_step_begin(None, SimpleNamespace(global_step=step), None, model=model)
    assert controller.history == [(0, 0.0), (10, 0.5), (20, 1.0)]
