"""The tiny OpenVLA-style model with OpenVLA's real vision structure: Prismatic's fused dinosiglip backbone.

``vision_backbone.featurizer`` is timm's ``vit_large_patch14_reg4_dinov2`` and ``vision_backbone.fused_featurizer``
timm's ``vit_so400m_patch14_siglip_224``, built as OpenVLA's Hugging Face code builds them (``num_classes=0``,
``img_size``, ``act_layer``) but tiny (``timm_model_args``); each returns its second-to-last block's patch tokens
(``get_intermediate_layers``), their LayerScale ``gamma`` is renamed ``scale_factor`` as OpenVLA's code does
(transformers renames parameters called ``gamma`` when it loads), and the 6-channel pixel values (DINOv2's
normalisation, then SigLIP's) are split between them. The projector is Prismatic's fused GELU MLP (fc1, fc2, fc3);
the Llama, the decoding and ``predict_action`` are the tiny OpenVLA-style model's.
"""

import types

import timm
import torch
from timm.models.vision_transformer import LayerScale

from .configuration_tinydinosiglip import TinyDinoSigLIPConfig
from .modeling_tinyvla import TinyVLAForActionPrediction


def _layer_scale_forward(self, x):
    return x.mul_(self.scale_factor) if self.inplace else x * self.scale_factor


def _rename_layer_scale(module):
    for layer in module.modules():
        if isinstance(layer, LayerScale):
            layer.scale_factor = torch.nn.Parameter(layer.gamma.detach().clone())
            del layer.gamma
            layer.forward = types.MethodType(_layer_scale_forward, layer)


class TinyDinoSigLIPBackbone(torch.nn.Module):
    def __init__(self, config):
        super().__init__()
        vits = [timm.create_model(config.timm_model_ids[i], pretrained=False, num_classes=0,
                                  img_size=config.image_sizes[i], act_layer=config.timm_override_act_layers[i],
                                  **config.timm_model_args[i]) for i in range(2)]
        self.featurizer, self.fused_featurizer = vits
        for vit in vits:
            _rename_layer_scale(vit)
        self.embed_dim = sum(vit.embed_dim for vit in vits)

    @staticmethod
    def _second_to_last(vit, pixels):
        return vit.get_intermediate_layers(pixels, n={len(vit.blocks) - 2})[0]

    def forward(self, pixel_values):
        dino, siglip = torch.split(pixel_values, [3, 3], dim=1)
        return torch.cat([self._second_to_last(self.featurizer, dino),
                          self._second_to_last(self.fused_featurizer, siglip)], dim=2)


class TinyDinoSigLIPProjector(torch.nn.Module):
    def __init__(self, vision_dim, llm_dim):
        super().__init__()
        self.fc1 = torch.nn.Linear(vision_dim, 4 * vision_dim)
        self.fc2 = torch.nn.Linear(4 * vision_dim, llm_dim)
        self.fc3 = torch.nn.Linear(llm_dim, llm_dim)
        self.act_fn1, self.act_fn2 = torch.nn.GELU(), torch.nn.GELU()

    def forward(self, patches):
        return self.fc3(self.act_fn2(self.fc2(self.act_fn1(self.fc1(patches)))))


class TinyDinoSigLIPForActionPrediction(TinyVLAForActionPrediction):
    config_class = TinyDinoSigLIPConfig

    def __init__(self, config):
        super().__init__(config)
        del self.projector  # the base's patch projector: replaced by the vision backbone and Prismatic's MLP
        self.vision_backbone = TinyDinoSigLIPBackbone(config)
        self.projector = TinyDinoSigLIPProjector(self.vision_backbone.embed_dim,
                                                 self.language_model.config.hidden_size)
        self.post_init()

    def _patches(self, pixel_values):
        return self.projector(self.vision_backbone(pixel_values.to(self.projector.fc1.weight.dtype)))
