"""OpenVLA-family adapter (OpenVLA-7B, OpenVLA-fractal and the four ReVLA checkpoints).

Mirrors SimplerEnv's ``OpenVLAInference`` for the Google robot: resize to 224x224 with
INTER_AREA, hand ``processor(prompt, image)`` to ``predict_action(..., unnorm_key=...,
do_sample=False)`` (which unnormalises with BOUNDS_Q99 inside the model code), turn the Euler
rotation into a rotation vector and the gripper "open" value into SimplerEnv's relative sticky
gripper command. The checkpoints differ only in config (``policies/*.yaml``).

Batched (``infer_batch``, for a server gathering its connections' requests): OpenVLA's ``generate`` takes one
prompt at a time, so the adapter decodes greedily itself, as ``predict_action`` does: the empty token 29871
after the prompt, one multimodal forward pass of the whole batch (its cache kept), then the action's remaining
tokens one step at a time through ``model.language_model`` with that cache, each the argmax; the tokens are
turned into actions with the model's own ``bin_centers``, ``vocab_size`` and ``get_action_stats``. Prompts of
different token lengths (a suite's targets: "pick pear", "pick tomato soup can") share the pass, padded on the
right and masked out (OpenVLA's forward inserts the image patches after the first token and an unmasked
patch span into the mask it is given): every row keeps its own token positions, its first action token is read
at its own last prompt token, and the later ones are fed at their own positions (``position_ids``), so a row
attends to exactly what it attends to alone.

torch, transformers and Pillow are imported in the constructor, not at module import.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ...benchmark.rotations import euler_xyz_to_axis_angle
from .. import conversions
from ..base import PolicyError, PolicyUnavailable, observation_rgb, one_line
from ..extras import require, torch_device
from ..settings import LearnedSettings, check_choice, check_learned, check_positive_int, check_text
from .learned import LearnedPolicy

DTYPES = ("auto", "bfloat16", "float16", "float32")
EMPTY_TOKEN = 29871  # the token OpenVLA's predict_action appends after the prompt ('▁', as at training time)
BATCHED_DECODING_API = ("language_model", "vocab_size", "bin_centers", "get_action_stats", "get_action_dim")
ATTN_IMPLEMENTATIONS = ("auto", "flash_attention_2", "sdpa", "eager")


@dataclass(frozen=True)
class OpenVLASettings(LearnedSettings):
    unnorm_key: str
    prompt_format: str = "raw"
    sticky_repeat: int = 15
    dtype: str = "bfloat16"
    device: str = "auto"
    attn_implementation: str = "auto"

    def __post_init__(self) -> None:
        check_learned(self, resize=("area",), gripper=("sticky_relative",))
        check_text("unnorm_key", self.unnorm_key)
        check_choice("prompt_format", self.prompt_format, conversions.PROMPT_FORMATS)
        check_positive_int("sticky_repeat", self.sticky_repeat)
        check_choice("history", self.history, (1,))  # OpenVLA sees one frame
        check_choice("ensemble", self.ensemble, (1,))  # and predicts one action
        check_choice("dtype", self.dtype, DTYPES)
        check_text("device", self.device)
        check_choice("attn_implementation", self.attn_implementation, ATTN_IMPLEMENTATIONS)


class OpenVLAPolicy(LearnedPolicy):
    """An OpenVLA-architecture checkpoint loaded with Hugging Face ``trust_remote_code``."""

    settings_class = OpenVLASettings
    label = "OpenVLA"
    extra = "openvla"

    def __init__(self, config: Mapping[str, Any]) -> None:
        super().__init__(config)
        self._torch = require("torch", policy=self.label, extra=self.extra)
        transformers = require("transformers", policy=self.label, extra=self.extra)
        self._pil_image = require("PIL.Image", policy=self.label, extra=self.extra)

        self.device = torch_device(self._torch, self.settings.device)
        self.dtype = _resolve_dtype(self._torch, self.settings.dtype, self.device)
        self.attn_implementation = _resolve_attn(self.settings.attn_implementation, self.device)
        self.source = self.checkpoint_source()  # a local directory, a cached hub snapshot, or a hub id to download
        self.processor, self.model = self._load(transformers)
        self._check_unnorm_key()
        # a checkpoint whose code lacks OpenVLA's decoding attributes is batched one request at a time
        self.batched_decoding = all(hasattr(self.model, name) for name in BATCHED_DECODING_API)
        self._new_episode_state()

    def _new_episode_state(self) -> None:
        self._gripper = conversions.StickyGripper(self.settings.sticky_repeat)

    # Loading ---------------------------------------------------------------------------------

    def _load(self, transformers: Any) -> tuple[Any, Any]:
        # OpenVLA's remote code is written for transformers 4.40.1, where the auto class is
        # AutoModelForVision2Seq and the dtype keyword torch_dtype; transformers 5 renamed them
        # to AutoModelForImageTextToText and dtype.
        legacy = hasattr(transformers, "AutoModelForVision2Seq")
        auto_model = transformers.AutoModelForVision2Seq if legacy else transformers.AutoModelForImageTextToText
        dtype_keyword = "torch_dtype" if legacy else "dtype"
        try:
            processor = transformers.AutoProcessor.from_pretrained(self.source, trust_remote_code=True)
            model = auto_model.from_pretrained(
                self.source,
                trust_remote_code=True,
                attn_implementation=self.attn_implementation,
                low_cpu_mem_usage=True,
                **{dtype_keyword: self.dtype},
            ).to(self.device)
        except (OSError, ValueError, ImportError, KeyError) as exc:
            hint = "" if legacy else f" (OpenVLA's own code needs transformers==4.40.1, not {transformers.__version__})"
            raise PolicyUnavailable(
                f"cannot load {self.label} checkpoint {self.settings.checkpoint!r} "
                f"({type(exc).__name__}: {one_line(exc)[:300]}): download it with "
                f"`huggingface-cli download {self.settings.checkpoint}` or pass --checkpoint PATH{hint}"
            ) from exc
        model.eval()
        return processor, model

    def _check_unnorm_key(self) -> None:
        norm_stats = getattr(self.model, "norm_stats", None)
        if isinstance(norm_stats, Mapping) and self.settings.unnorm_key not in norm_stats:
            raise PolicyError(
                f"unnorm_key {self.settings.unnorm_key!r} is not in the checkpoint's norm_stats "
                f"(available: {', '.join(sorted(norm_stats))})"
            )

    # Protocol --------------------------------------------------------------------------------

    def reset(self, instruction: str) -> None:
        self._instruction = instruction
        self._gripper.reset()

    def prompt(self, instruction: str) -> str:
        return conversions.format_prompt(instruction, self.settings.prompt_format)

    def prepare(self, observation: Mapping[str, Any]) -> Any:
        """The processor's inputs (``input_ids``, ``pixel_values``) for SimplerEnv's resized frame and prompt."""
        instruction = self._follow_instruction(observation)
        image = self._pil_image.fromarray(conversions.resize_area(observation_rgb(observation), self.settings.image_size))
        return self.processor(self.prompt(instruction), image)

    def infer(self, inputs: Any) -> np.ndarray:
        """The model's unnormalised 7-D output, [xyz, roll pitch yaw, open gripper in [0, 1]], by ``predict_action``."""
        with self._torch.inference_mode():
            raw = self.model.predict_action(**inputs.to(self.device, dtype=self.dtype),
                                            unnorm_key=self.settings.unnorm_key, do_sample=False)
        return self._checked(raw)

    def infer_batch(self, requests: Sequence[Any]) -> list[np.ndarray]:
        """``infer`` for many requests: one greedy decoding of the whole batch, prompts padded to one length."""
        if not self.batched_decoding or len(requests) == 1:
            return [self.infer(inputs) for inputs in requests]
        return [self._checked(raw) for raw in self._decode_batch(requests)]

    def _decode_batch(self, requests: Sequence[Any]) -> np.ndarray:
        torch, model, key = self._torch, self.model, self.settings.unnorm_key
        prompts = [inputs["input_ids"][0] for inputs in requests]
        prompts = [p if int(p[-1]) == EMPTY_TOKEN else torch.cat([p, p.new_full((1,), EMPTY_TOKEN)]) for p in prompts]
        lengths = torch.tensor([len(p) for p in prompts], device=self.device)
        width = int(lengths.max())
        padded = [torch.cat([p, p.new_full((width - len(p),), EMPTY_TOKEN)]) for p in prompts]
        input_ids = torch.stack(padded).to(self.device)
        attention_mask = (torch.arange(width, device=self.device)[None, :] < lengths[:, None]).long()
        pixel_values = torch.cat([inputs["pixel_values"] for inputs in requests]).to(self.device, dtype=self.dtype)
        rows = torch.arange(len(prompts), device=self.device)
        dim = model.get_action_dim(key)
        with torch.inference_mode():
            out = model(input_ids=input_ids, attention_mask=attention_mask, pixel_values=pixel_values, use_cache=True)
            multimodal_width = out.logits.shape[1]
            last = multimodal_width - width + lengths - 1  # each row's last prompt token, after the image patches
            mask = torch.cat([attention_mask[:, :1], attention_mask.new_ones((len(prompts), multimodal_width - width)),
                              attention_mask[:, 1:]], dim=1)
            tokens = [out.logits[rows, last].argmax(dim=-1)]
            for step in range(1, dim):
                mask = torch.cat([mask, mask.new_ones((len(prompts), 1))], dim=1)
                out = model.language_model(input_ids=tokens[-1][:, None], attention_mask=mask,
                                           position_ids=(last + step)[:, None], past_key_values=out.past_key_values,
                                           use_cache=True)
                tokens.append(out.logits[:, -1].argmax(dim=-1))
        tokens = torch.stack(tokens, dim=1).cpu().numpy()
        bins = np.clip(model.vocab_size - tokens - 1, 0, model.bin_centers.shape[0] - 1)
        normalized = model.bin_centers[bins]
        stats = model.get_action_stats(key)
        mask = np.asarray(stats.get("mask", np.ones_like(stats["q01"], dtype=bool)), dtype=bool)
        high, low = np.asarray(stats["q99"]), np.asarray(stats["q01"])
        return np.where(mask, 0.5 * (normalized + 1) * (high - low) + low, normalized)

    def _checked(self, raw: Any) -> np.ndarray:
        raw = np.asarray(raw, dtype=np.float64).reshape(-1)
        if raw.shape != (7,):
            raise PolicyError(f"{self.label} predicted {raw.shape[0]} action values, expected 7")
        return raw

    def finish(self, raw: np.ndarray) -> np.ndarray:
        return self.scaled_action(raw[:3], euler_xyz_to_axis_angle(*raw[3:6]), self._gripper.step(raw[6]))

    def close(self) -> None:
        self.model = None
        self.processor = None

    def describe(self) -> dict[str, Any]:
        record = super().describe()
        record.update(
            {
                "prompt_format": self.settings.prompt_format,
                "prompt_example": self.prompt("pick coke can"),
                "unnorm_key": self.settings.unnorm_key,
                "checkpoint_source": self.source,
                "device": str(self.device),
                "dtype": str(self.dtype).removeprefix("torch."),
                "attn_implementation": self.attn_implementation,
                "batched_decoding": ("greedy, prompts padded to one pass" if self.batched_decoding
                                     else "one request at a time"),
                "transformers_version": _version("transformers"),
                "torch_version": _version("torch"),
            }
        )
        return record


def _resolve_dtype(torch: Any, dtype: str, device: Any) -> Any:
    if dtype == "auto":
        dtype = "bfloat16" if device.type == "cuda" else "float32"
    return getattr(torch, dtype)


def _resolve_attn(attn: str, device: Any) -> str:
    """``auto``: FlashAttention 2 on CUDA when ``flash_attn`` is installed (as SimplerEnv), else eager.

    Eager attention works for every checkpoint and transformers version; set ``sdpa`` explicitly
    where the installed transformers supports it for the checkpoint.
    """
    if attn != "auto":
        return attn
    if device.type == "cuda":
        try:
            import flash_attn  # noqa: F401
        except ImportError:
            return "eager"
        return "flash_attention_2"
    return "eager"


def _version(distribution: str) -> str | None:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(distribution)
    except PackageNotFoundError:
        return None
