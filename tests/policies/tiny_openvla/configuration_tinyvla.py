from transformers import PretrainedConfig


class TinyVLAConfig(PretrainedConfig):
    model_type = "tinyvla"

    def __init__(self, norm_stats=None, image_size=224, **kwargs):
        self.norm_stats = norm_stats or {}
        self.image_size = image_size
        super().__init__(**kwargs)
