from transformers import PretrainedConfig


class TinyVLAConfig(PretrainedConfig):
    """OpenVLA's config fields the adapter and ``predict_action`` read, and a tiny Llama's ``llama_config``."""

    model_type = "tinyvla"

    def __init__(self, norm_stats=None, image_size=224, patch_size=14, llama_config=None, n_action_bins=256,
                 pad_to_multiple_of=64, **kwargs):
        self.norm_stats = norm_stats or {}
        self.image_size = image_size
        self.patch_size = patch_size
        self.llama_config = dict(llama_config or {})
        self.n_action_bins = n_action_bins
        self.pad_to_multiple_of = pad_to_multiple_of
        super().__init__(**kwargs)

    def get_text_config(self, *args, **kwargs):
        """The language model's config (newer transformers size their caches from it)."""
        from transformers import LlamaConfig

        return LlamaConfig(**self.llama_config)
