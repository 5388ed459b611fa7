import json
import os

import numpy as np
import torch
from transformers import BatchFeature

from .processing_tinyvla import BOS, BYTE_OFFSET, TinyVLAProcessor


class TinyDinoSigLIPImageProcessor:
    """Prismatic's image processor for the fused backbone ("resize-naive"): the image resized to each encoder's
    input size (bicubic), scaled to [0, 1], normalised with that encoder's mean and std; the channels stacked."""

    def __init__(self, input_sizes, means, stds):
        self.input_sizes, self.means, self.stds = input_sizes, means, stds

    def __call__(self, images, return_tensors="pt"):
        from PIL import Image

        image = images.convert("RGB")
        stacks = []
        for size, mean, std in zip(self.input_sizes, self.means, self.stds):
            height, width = size[-2:]
            resized = image if image.size == (width, height) else image.resize((width, height), Image.BICUBIC)
            pixels = np.asarray(resized, dtype=np.float32) / 255.0
            stacks.append((pixels - np.asarray(mean, np.float32)) / np.asarray(std, np.float32))
        stacked = torch.from_numpy(np.concatenate(stacks, axis=-1)).permute(2, 0, 1)[None].contiguous()
        return BatchFeature({"pixel_values": stacked})


class TinyDinoSigLIPProcessor(TinyVLAProcessor):
    """(text, PIL image) -> input_ids and attention_mask as the tiny processor, pixel_values (1, 6, 224, 224)."""

    def __init__(self, image_size=224, input_sizes=None, means=None, stds=None):
        super().__init__(image_size)
        self.image_processor = TinyDinoSigLIPImageProcessor(input_sizes, means, stds)

    @classmethod
    def from_pretrained(cls, path, **kwargs):
        with open(os.path.join(path, "preprocessor_config.json")) as f:
            config = json.load(f)
        return cls(config["image_size"], config["input_sizes"], config["means"], config["stds"])

    def __call__(self, text, images):
        input_ids = torch.tensor([[BOS] + [BYTE_OFFSET + b for b in text.encode("utf-8")]], dtype=torch.long)
        return BatchFeature({"input_ids": input_ids, "attention_mask": torch.ones_like(input_ids),
                             "pixel_values": self.image_processor(images)["pixel_values"]})
