# Octo-Base as SimplerEnv's OctoInference drives it on the Google robot (policy_setup google_robot).
name: octo-base
display_name: Octo
description: Octo-Base (93M), JAX
adapter: octo
checkpoint: rail-berkeley/octo-base   # Hugging Face id (loaded as hf://...) or a local directory
protocol:                         # only what differs from the benchmark's (scenes/suites.yaml), as SimplerEnv's
  sim_freq: 501                   # scripts/octo_pick_coke_can_visual_matching.sh runs it: --sim-freq 501
unnorm_key: fractal20220817_data  # mean/std of dataset_statistics[unnorm_key]["action"], all 7 dims
image_size: [256, 256]            # width, height
resize: lanczos                   # TF lanczos3 with antialias (SimplerEnv's) where TensorFlow imports, else Pillow LANCZOS;
                                  # lanczos_tf / lanczos_pillow force one (the record names the one that ran)
gripper: sticky_relative          # SimplerEnv's relative gripper, held for sticky_repeat steps
sticky_repeat: 15
history: 2                        # frames per step (the first step sends 1, pad mask all ones)
action_horizon: 4                 # actions per predicted chunk
ensemble: 4                       # chunks averaged per step (1 = execute each chunk's first action)
ensemble_temperature: 0.0         # weights exp(-t * i), i = 0 for the oldest: 0 = uniform average
seed: 0                           # jax.random.PRNGKey(seed), split 5 times, then once per step
rng: simpler_process              # simpler_process: the key SimplerEnv's process holds at this episode (its place
                                  # in the position loop x max_episode_steps splits), so results match the published
                                  # protocol in any run order; per_episode: the same fresh key for every episode
action_scale: 1.0
