import numpy as np
import torch
from transformers import PreTrainedModel

from .configuration_tinyvla import TinyVLAConfig


class TinyVLAForActionPrediction(PreTrainedModel):
    """normalized = clamp(W @ [mean R, mean G, mean B, 1], -1, 1), W of shape (7, 4)."""

    config_class = TinyVLAConfig
    main_input_name = "pixel_values"

    def __init__(self, config):
        super().__init__(config)
        self.head = torch.nn.Linear(4, 7, bias=False)
        self.norm_stats = config.norm_stats
        self.last_input_ids = None
        self.post_init()

    def _init_weights(self, module):
        if isinstance(module, torch.nn.Linear):
            torch.nn.init.zeros_(module.weight)

    def predict_action(self, input_ids=None, unnorm_key=None, pixel_values=None, do_sample=True, **kwargs):
        if do_sample:
            raise ValueError("the evaluation must decode greedily (do_sample=False)")
        self.last_input_ids = input_ids[0].tolist()
        colour = pixel_values.float().mean(dim=(2, 3))  # (1, 3), channels first
        features = torch.cat([colour, torch.ones_like(colour[:, :1])], dim=1).to(self.head.weight.dtype)
        normalized = self.head(features).clamp(-1.0, 1.0)[0].float().cpu().numpy().astype(np.float64)
        stats = self.norm_stats[unnorm_key]["action"]
        mask = np.asarray(stats.get("mask", [True] * len(stats["q01"])), dtype=bool)
        high, low = np.asarray(stats["q99"]), np.asarray(stats["q01"])
        return np.where(mask, 0.5 * (normalized + 1.0) * (high - low) + low, normalized)
