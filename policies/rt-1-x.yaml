# RT-1-X as SimplerEnv's RT1Inference runs it on the Google robot (policy_setup google_robot).
name: rt-1-x
display_name: RT1-X
description: RT-1-X, TensorFlow SavedModel run as a tf-agents policy
adapter: rt1x
# A local directory: the unpacked Open X-Embodiment release
# (gs://gdm-robotics-open-x-embodiment/open_x_embodiment_and_rt_x_oss/rt_1_x_tf_trained_for_002272480_step.zip),
# found relative to the working directory or to $OOD_BENCH_CHECKPOINT_DIR.
checkpoint: rt_1_x_tf_trained_for_002272480_step
language_encoder: https://tfhub.dev/google/universal-sentence-encoder-large/5   # or a local copy
image_size: [320, 256]            # width, height
resize: bilinear_pad              # tf.image.resize_with_pad, then tf.cast (640x512 -> a plain 2x bilinear downscale)
gripper: raw                      # gripper_closedness_action in [-1, 1] as is (+1 closes)
gripper_deadband: 0.01            # |gripper| below this becomes 0 (SimplerEnv's small-action filter)
history: 1                        # frames per call; the model keeps its own frame history in its policy state
ensemble: 1                       # no ensembling
action_scale: 1.0
