# OpenVLA-7B as SimplerEnv's openvla branch and the ReVLA paper evaluate it on the Google robot.
# Every OpenVLA-family config (openvla*, revla-*) runs the same adapter and differs only here.
name: openvla
display_name: OpenVLA
description: OpenVLA-7B (Open X-Embodiment mixture), Hugging Face custom code
adapter: openvla
checkpoint: openvla/openvla-7b    # Hugging Face id or a local directory (--checkpoint PATH_OR_ID)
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
