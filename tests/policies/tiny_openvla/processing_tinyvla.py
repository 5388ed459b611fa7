import json
import os

import numpy as np
import torch
from transformers import BatchFeature

BOS, BYTE_OFFSET = 1, 3  # Llama's <s>, and its byte-fallback tokens <0x00>... from id 3


class TinyVLAProcessor:
    """(text, PIL image) -> input_ids (<s> and the UTF-8 bytes as Llama's byte tokens), attention_mask,
    pixel_values in [0, 1]."""

    _auto_class = None

    def __init__(self, image_size=224):
        self.image_size = image_size

    @classmethod
    def register_for_auto_class(cls, auto_class="AutoProcessor"):
        cls._auto_class = auto_class

    @classmethod
    def from_pretrained(cls, path, **kwargs):
        with open(os.path.join(path, "preprocessor_config.json")) as f:
            return cls(image_size=json.load(f)["image_size"])

    def __call__(self, text, images):
        pixels = np.asarray(images.convert("RGB"), dtype=np.float32) / 255.0
        if pixels.shape != (self.image_size, self.image_size, 3):
            raise ValueError(f"expected a {self.image_size}x{self.image_size} image, got {pixels.shape}")
        input_ids = torch.tensor([[BOS] + [BYTE_OFFSET + b for b in text.encode("utf-8")]], dtype=torch.long)
        return BatchFeature(
            {
                "input_ids": input_ids,
                "attention_mask": torch.ones_like(input_ids),
                "pixel_values": torch.from_numpy(pixels).permute(2, 0, 1)[None].contiguous(),
            }
        )


def decode(input_ids):
    """The text of a prompt's token ids (without <s> and the appended empty token)."""
    return bytes(i - BYTE_OFFSET for i in input_ids if BYTE_OFFSET <= i < BYTE_OFFSET + 256).decode("utf-8")
