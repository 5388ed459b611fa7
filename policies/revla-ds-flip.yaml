# ReVLA (DS flip): an OpenVLA-architecture checkpoint from the ReVLA paper (Dey et al. 2024),
# run exactly like openvla.yaml; only the checkpoint differs.
# The model cards do not state which released checkpoint is which paper variant: the
# checkpoint below is inferred from the repository names. Override it with
# --checkpoint PATH_OR_ID.
name: revla-ds-flip
display_name: ReVLA (DS flip)
description: ReVLA variant 'DS flip' (paper Tables II-III)
adapter: openvla
checkpoint: Sombit/flip_dino_siglip_fractal  # inferred from the name (see above)
unnorm_key: fractal20220817_data  # BOUNDS_Q99 statistics inside the checkpoint's config
prompt_format: raw                # raw: the bare instruction, as SimplerEnv/ReVLA pass it;
                                  # openvla_template: "In: What action should the robot take to ...?\nOut:"
image_size: [224, 224]            # width, height
resize: area                      # cv2.INTER_AREA
gripper: sticky_relative          # SimplerEnv's relative gripper, held for sticky_repeat steps
sticky_repeat: 15
history: 1                        # frames per step
ensemble: 1                       # predictions averaged per step (no ensembling)
action_scale: 1.0
dtype: bfloat16                   # bfloat16 | float16 | float32 | auto (bfloat16 on CUDA, else float32)
device: auto                      # auto (cuda if available) | cuda | cuda:N | cpu
attn_implementation: auto         # auto (flash_attention_2 on CUDA with flash-attn, else eager) | sdpa | eager
