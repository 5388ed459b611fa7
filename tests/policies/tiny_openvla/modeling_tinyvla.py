"""A tiny model with OpenVLA's structure: image patches projected into a (tiny, real) Llama after <BOS>.

As OpenVLA's ``PrismaticForConditionalGeneration`` / ``OpenVLAForActionPrediction``: ``forward`` runs a
multimodal pass (any batch size: the patch embeddings inserted after the first token) or a cached one-token
step (batch size 1 only, as OpenVLA's code asserts), both through ``self.language_model``, a
``transformers.LlamaForCausalLM``; ``predict_action`` appends the empty token 29871, decodes the action's 7
tokens greedily with ``generate`` and turns them into bin centres unnormalised with BOUNDS_Q99 from
``norm_stats[unnorm_key]``; ``vocab_size``, ``bin_centers``, ``get_action_dim`` and ``get_action_stats`` are
OpenVLA's attributes.
"""

import numpy as np
import torch
from transformers import GenerationMixin, LlamaConfig, LlamaForCausalLM, PreTrainedModel

from .configuration_tinyvla import TinyVLAConfig

EMPTY_TOKEN = 29871  # what OpenVLA's predict_action appends after the prompt


def _cache_length(past_key_values):
    if past_key_values is None:
        return 0
    if hasattr(past_key_values, "get_seq_length"):
        return int(past_key_values.get_seq_length())
    return int(past_key_values[0][0].shape[2])


class TinyVLAForActionPrediction(PreTrainedModel, GenerationMixin):
    config_class = TinyVLAConfig
    _supports_cache_class = True

    def __init__(self, config):
        super().__init__(config)
        text = LlamaConfig(**config.llama_config)
        self.patch_size = config.patch_size
        self.projector = torch.nn.Linear(3 * config.patch_size**2, text.hidden_size)
        self.language_model = LlamaForCausalLM(text)
        self.norm_stats = config.norm_stats
        self.bins = np.linspace(-1, 1, config.n_action_bins)
        self.bin_centers = (self.bins[:-1] + self.bins[1:]) / 2.0
        self.vocab_size = text.vocab_size - config.pad_to_multiple_of
        self.last_input_ids = None  # the prompts the last multimodal pass saw, for the tests
        self.post_init()

    def get_input_embeddings(self):
        return self.language_model.get_input_embeddings()

    def _patches(self, pixel_values):
        p = self.patch_size
        patches = torch.nn.functional.unfold(pixel_values.to(self.projector.weight.dtype), kernel_size=p, stride=p)
        return self.projector(patches.transpose(1, 2))  # (batch, patches, hidden)

    def forward(self, input_ids=None, attention_mask=None, pixel_values=None, past_key_values=None, use_cache=None,
                return_dict=None, **kwargs):
        if _cache_length(past_key_values) > 0:  # cached generation: one token at a time
            assert input_ids.shape[0] == 1, "Generation is only currently supported for batch size of 1!"
            return self.language_model(input_ids=input_ids[:, -1:], past_key_values=past_key_values,
                                       use_cache=use_cache, return_dict=True)
        assert input_ids.shape[0] == pixel_values.shape[0], "one image per prompt"
        self.last_input_ids = input_ids.tolist()
        patches = self._patches(pixel_values)
        embeddings = self.get_input_embeddings()(input_ids)
        multimodal = torch.cat([embeddings[:, :1], patches, embeddings[:, 1:]], dim=1)
        mask = None
        if attention_mask is not None:  # OpenVLA's processor's mask, the patches and any appended token attended
            ones = torch.ones(multimodal.shape[:2], dtype=attention_mask.dtype, device=attention_mask.device)
            mask = torch.cat([attention_mask[:, :1], ones[:, : patches.shape[1]], attention_mask[:, 1:]], dim=1)
            mask = torch.cat([mask, ones[:, mask.shape[1]:]], dim=1)
        return self.language_model(inputs_embeds=multimodal, attention_mask=mask, past_key_values=past_key_values,
                                   use_cache=use_cache, return_dict=True)

    def prepare_inputs_for_generation(self, input_ids, past_key_values=None, attention_mask=None, pixel_values=None,
                                      use_cache=None, **kwargs):
        if input_ids.shape[0] > 1:
            raise ValueError("Generation with batch size > 1 is not currently supported!")
        return {"input_ids": input_ids, "past_key_values": past_key_values, "attention_mask": attention_mask,
                "pixel_values": pixel_values, "use_cache": use_cache}

    def predict_action(self, input_ids=None, unnorm_key=None, **kwargs):
        if not torch.all(input_ids[:, -1] == EMPTY_TOKEN):
            input_ids = torch.cat([input_ids, torch.full((1, 1), EMPTY_TOKEN, dtype=torch.long, device=input_ids.device)],
                                  dim=1)
        dim = self.get_action_dim(unnorm_key)
        generated = self.generate(input_ids, max_new_tokens=dim, **kwargs)
        tokens = generated[0, -dim:].cpu().numpy()
        bins = np.clip(self.vocab_size - tokens - 1, 0, self.bin_centers.shape[0] - 1)
        normalized = self.bin_centers[bins]
        stats = self.get_action_stats(unnorm_key)
        mask = np.asarray(stats.get("mask", np.ones_like(stats["q01"], dtype=bool)), dtype=bool)
        high, low = np.asarray(stats["q99"]), np.asarray(stats["q01"])
        return np.where(mask, 0.5 * (normalized + 1) * (high - low) + low, normalized)

    def get_action_dim(self, unnorm_key=None):
        return len(self.norm_stats[unnorm_key]["action"]["q01"])

    def get_action_stats(self, unnorm_key=None):
        return self.norm_stats[unnorm_key]["action"]
