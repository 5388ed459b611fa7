# Where ood-bench's assets come from. `scripts/make_asset_manifest.py` expands these patterns against a
# path-faithful mirror of the upstream repositories (<owner>/<repo>/<path>) and writes assets/manifest.json with
# each file's commit, size and sha256; the fetcher only ever reads the manifest. `files` are the scene's own;
# `objects` are expanded once for each catalogue entry of the folder `catalogue` names ({model}: the entry's
# `model`, or its id), so a new object needs its catalogue entry and a regenerated manifest, nothing here.
repositories:
  simpler-env/ManiSkill2_real2sim:
    commit: ef7a4d4fdf4b69f2c2154db5b15b9ac8dfe10682
    license: Apache-2.0
    files:
      robot:
        - mani_skill2_real2sim/assets/descriptions/googlerobot_description/google_robot_meta_sim_fix_wheel_fix_fingertip{texture}.urdf
        - mani_skill2_real2sim/assets/descriptions/googlerobot_description/3obj{texture}/*
        - mani_skill2_real2sim/assets/descriptions/googlerobot_description/coarse_meshes/*
      overlay:
        - data/real_inpainting/google_coke_can_real_eval_1.png
    objects:
      catalogue: assets/simpler
      group: simpler_objects
      files:
        - data/custom/info_pick_custom_v0.json
        - data/custom/models/{model}/*
  elpis-lab/YCB_Dataset:
    commit: b7d8884aff05a801df77486fbc87ebdc7716b309
    license: MIT (models CC BY 4.0, ycbbenchmarks.com)
    objects:
      catalogue: assets/ycb
      group: ycb
      files:
        - ycb/{model}.urdf
        - ycb/{model}/*
