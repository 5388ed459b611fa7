from .configuration_tinyvla import TinyVLAConfig

# OpenVLA's dinosiglip-vit-so-224px backbone (Prismatic's configuration_prismatic.py)
TIMM_MODEL_IDS = ["vit_large_patch14_reg4_dinov2.lvd142m", "vit_so400m_patch14_siglip_224"]


class TinyDinoSigLIPConfig(TinyVLAConfig):
    """The tiny OpenVLA-style config plus Prismatic's vision backbone fields: ``timm_model_ids``, ``image_sizes``,
    ``timm_override_act_layers``, ``use_fused_vision_backbone``, and ``timm_model_args`` (tiny widths and depths
    for ``timm.create_model``, which OpenVLA's configs do not have)."""

    model_type = "tinydinosiglip"

    def __init__(self, timm_model_ids=None, image_sizes=None, timm_override_act_layers=None, timm_model_args=None,
                 use_fused_vision_backbone=True, vision_backbone_id="dinosiglip-vit-so-224px",
                 image_resize_strategy="resize-naive", **kwargs):
        self.timm_model_ids = list(timm_model_ids or TIMM_MODEL_IDS)
        self.image_sizes = list(image_sizes or [224, 224])
        self.timm_override_act_layers = list(timm_override_act_layers or [None, None])
        self.timm_model_args = [dict(a) for a in (timm_model_args or [{}, {}])]
        self.use_fused_vision_backbone = use_fused_vision_backbone
        self.vision_backbone_id = vision_backbone_id
        self.image_resize_strategy = image_resize_strategy
        super().__init__(**kwargs)
