"""The reversal schedule of ReVLA's training (Sec. IV-B), applied in place to a model that trains.

While the vision backbone is frozen and the rest of OpenVLA trains on Fractal, the reverted encoders are set to

    theta(step) = (1 - alpha(step)) * theta_OpenVLA + alpha(step) * theta_pretrained

``gradual``: alpha rises by 1/k every n optimizer steps, alpha(step) = min(step // n, k) / k, so it is 0 until
step n, 1/k from n, ..., and exactly 1 from step N = k n on (the paper: N = 100K, n = 10K, k = 10). ``flip``: alpha
= 1 from step 0. ``ReversalSchedule`` is that function; ``ReversalController`` applies it to a model:

    controller = ReversalController(vla, pretrained, ReversalSchedule("gradual", 100_000, 10_000), backbones="ds")
    optimizer = AdamW([p for p in vla.parameters() if p.requires_grad], ...)   # after: the encoders are frozen
    for step, batch in enumerate(loader):
        controller.step(step)            # the merge of this step, done only when alpha changes
        ...forward, backward, optimizer.step()...

It keeps the encoders' weights at construction (theta_OpenVLA) and the pretrained ones on ``keep_on`` (CPU by
default), freezes the encoders (``freeze="vision_backbone"``: the whole vision backbone, as the paper trains;
``"reverted"``: only the reverted encoders), and each merge starts from those copies, never from the previous
merge. ``trainer_callback(controller)`` is the same for a Hugging Face ``Trainer`` (``state.global_step``).
docs/revla.md has the worked example against OpenVLA's own ``vla-scripts/finetune.py`` loop.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from .checkpoint import BACKBONES, PREFIXES, ROLE_NAMES
from .encoders import match
from .errors import RevlaError

MODES = ("gradual", "flip")
PAPER = dict(total_steps=100_000, interval=10_000)  # N and n of the paper
FREEZE = ("vision_backbone", "reverted")


@dataclass(frozen=True)
class ReversalSchedule:
    """alpha as a function of the optimizer step: ``gradual`` (N = ``total_steps``, n = ``interval``) or ``flip``."""

    mode: str = "gradual"
    total_steps: int = PAPER["total_steps"]
    interval: int = PAPER["interval"]

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise RevlaError(f"unknown reversal mode {self.mode!r}: gradual or flip")
        for label, value in (("total_steps", self.total_steps), ("interval", self.interval)):
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise RevlaError(f"{label} must be a positive integer, got {value!r}")
        if self.total_steps % self.interval:
            raise RevlaError(f"total_steps N = {self.total_steps} is not a multiple of interval n = {self.interval} "
                             f"(the paper's N = k n)")

    @property
    def stages(self) -> int:
        """k = N / n: the number of raises of alpha."""
        return self.total_steps // self.interval

    def __call__(self, step: int) -> float:
        return self.alpha(step)

    def alpha(self, step: int) -> float:
        if isinstance(step, bool) or int(step) != step or step < 0:
            raise RevlaError(f"step must be an integer >= 0, got {step!r}")
        if self.mode == "flip":
            return 1.0
        stage = min(int(step) // self.interval, self.stages)
        return 1.0 if stage == self.stages else stage / self.stages

    def boundaries(self) -> list[tuple[int, float]]:
        """(first step, alpha) of every stage: [(0, 0), (n, 1/k), ..., (N, 1)] (flip: [(0, 1)])."""
        if self.mode == "flip":
            return [(0, 1.0)]
        return [(i * self.interval, self.alpha(i * self.interval)) for i in range(self.stages + 1)]


class ReversalController:
    """Applies a ``ReversalSchedule`` in place to the encoders of an OpenVLA-architecture model that trains.

    ``model``: the model, or a wrapper of it (DDP's ``.module``, PEFT's ``base_model.model``): the encoders are
    found as the submodules whose names end in ``vision_backbone.featurizer`` / ``.fused_featurizer``.
    ``pretrained``: {"dino": state dict, "siglip": state dict} in timm's names (``encoders.load_pretrained(...)
    .state``), or ``Pretrained`` objects. ``source``: the encoders' OpenVLA weights in the same form, needed only when
    training resumes with alpha already above 0; by default they are copied from the model here.
    """

    def __init__(self, model: Any, pretrained: dict[str, Any], schedule: ReversalSchedule, backbones: str = "ds",
                 *, freeze: str = "vision_backbone", source: dict[str, Any] | None = None, keep_on: str = "cpu"):
        import torch

        if backbones not in BACKBONES:
            raise RevlaError(f"unknown backbones {backbones!r}: d or ds")
        if freeze not in FREEZE:
            raise RevlaError(f"freeze must be one of {', '.join(FREEZE)}, got {freeze!r}")
        self.schedule, self.backbones, self.alpha, self.history = schedule, backbones, None, []
        self._torch, self._given_source = torch, source is not None
        self._params: dict[str, list[tuple[Any, Any, Any]]] = {}  # role -> [(parameter, source, pretrained)]
        modules = _find_encoders(model)
        for role in BACKBONES[backbones]:
            if role not in modules:
                raise RevlaError(f"the model has no {PREFIXES[role].rstrip('.')} ({ROLE_NAMES[role]} encoder) to revert")
            module = modules[role]
            tensors = dict(module.named_parameters())
            state = _state(pretrained.get(role), f"pretrained[{role!r}]")
            pairs = match(role, {k: tuple(v.shape) for k, v in tensors.items()},
                          {k: tuple(v.shape) for k, v in state.items()}, where="the model")
            base = _state(source[role], f"source[{role!r}]") if source else None
            if base is not None:
                match(role, {k: tuple(v.shape) for k, v in tensors.items()},
                      {k: tuple(v.shape) for k, v in base.items()}, where="the model", encoder="source encoder")
            entries = []
            for name, parameter in tensors.items():
                original = base[pairs[name]] if base is not None else parameter
                entries.append((parameter, original.detach().to(keep_on, copy=True),
                                state[pairs[name]].detach().to(keep_on, copy=True)))
            self._params[role] = entries
        frozen = [modules["backbone"]] if freeze == "vision_backbone" and "backbone" in modules else \
            [modules[r] for r in BACKBONES[backbones]]
        for module in frozen:
            module.requires_grad_(False)

    def step(self, step: int) -> float:
        """Set the encoders to this step's alpha (a merge only when alpha changed); returns alpha."""
        alpha = self.schedule.alpha(step)
        if alpha == self.alpha:
            return alpha
        if self.alpha is None and 0.0 < alpha < 1.0 and not self._given_source:
            raise RevlaError(f"the reversal starts at step {step} with alpha {alpha:g}: the model's encoders are "
                             f"already merged, so pass source= the original OpenVLA encoders to resume")
        with self._torch.no_grad():
            for entries in self._params.values():
                for parameter, source, pretrained in entries:
                    if alpha == 0.0:
                        value = source
                    elif alpha == 1.0:
                        value = pretrained
                    else:
                        value = (1.0 - alpha) * source.float() + alpha * pretrained.float()
                    parameter.copy_(value.to(parameter.device, parameter.dtype))
        self.alpha = alpha
        self.history.append((int(step), alpha))
        return alpha

    def state_dict(self) -> dict:
        return dict(alpha=self.alpha, history=list(self.history), schedule=vars(self.schedule).copy(),
                    backbones=self.backbones)


def _state(value: Any, label: str) -> dict[str, Any]:
    if value is None:
        raise RevlaError(f"{label} is missing")
    value = getattr(value, "state", value)  # a Pretrained
    if not isinstance(value, dict):
        raise RevlaError(f"{label} must be a state dict of tensors")
    return value


def _find_encoders(model: Any) -> dict[str, Any]:
    found = {}
    for name, module in model.named_modules():
        for role, prefix in PREFIXES.items():
            if name == prefix.rstrip(".") or name.endswith("." + prefix.rstrip(".")):
                found.setdefault(role, module)
        if name == "vision_backbone" or name.endswith(".vision_backbone"):
            found.setdefault("backbone", module)
    return found


def trainer_callback(controller: ReversalController):
    """A ``transformers.TrainerCallback`` that applies the schedule at the start of every optimizer step."""
    from transformers import TrainerCallback

    class ReversalCallback(TrainerCallback):
        def on_train_begin(self, args, state, control, **kwargs):
            controller.step(state.global_step)

        def on_step_begin(self, args, state, control, **kwargs):
            controller.step(state.global_step)

    return ReversalCallback()
