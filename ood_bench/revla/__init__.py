"""ReVLA as software (Dey et al. 2024, "Reverting Visual Domain Limitation of Robotic Foundation Models").

    merge       backbone reversal by model merging (Sec. IV-B): an OpenVLA-architecture checkpoint whose DINOv2
                (and SigLIP) encoders are merged towards their pretrained weights,
                theta = (1 - alpha) theta_OpenVLA + alpha theta_pretrained; ``ood-bench revla merge``
    schedule    the reversal schedule of training (gradual: alpha up by 1/k every n steps; flip: alpha = 1 from
                step 0), applied in place to a model in a PyTorch loop or a Hugging Face Trainer
    probe       the depth probe (Fig. 3): RGB-D pairs rendered from the benchmark's scenes, patch features of a
                policy's vision encoder, a closed-form ridge probe (or a small DPT head) regressing log-depth;
                ``ood-bench probe render`` / ``ood-bench probe depth``
    cli         the ``revla`` and ``probe`` sub-commands

Nothing here is imported by the rest of ood-bench except the CLI's sub-command table; the modules import torch,
timm, safetensors and the simulator only inside the functions that need them, so ``ood-bench --help`` stays light
in every environment.
"""
