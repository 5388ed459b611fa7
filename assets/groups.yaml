# Which upstream files ood-bench needs. `scripts/make_asset_manifest.py` expands these globs against a
# mirror of the upstream repositories (path-faithful: <owner>/<repo>/<path>) and writes assets/manifest.json
# with each file's commit and sha256. The fetcher only ever reads the manifest.
repositories:
  simpler-env/ManiSkill2_real2sim:
    commit: ef7a4d4fdf4b69f2c2154db5b15b9ac8dfe10682
    license: Apache-2.0
    groups:
      robot:
        - mani_skill2_real2sim/assets/descriptions/googlerobot_description/google_robot_meta_sim_fix_wheel_fix_fingertip.urdf
        - mani_skill2_real2sim/assets/descriptions/googlerobot_description/google_robot_meta_sim_fix_wheel_fix_fingertip_recolor_tabletop_visual_matching_1.urdf
        - mani_skill2_real2sim/assets/descriptions/googlerobot_description/google_robot_meta_sim_fix_wheel_fix_fingertip_recolor_tabletop_visual_matching_2.urdf
        - mani_skill2_real2sim/assets/descriptions/googlerobot_description/google_robot_meta_sim_fix_wheel_fix_fingertip_recolor_cabinet_visual_matching_1.urdf
        - mani_skill2_real2sim/assets/descriptions/googlerobot_description/3obj/*
        - mani_skill2_real2sim/assets/descriptions/googlerobot_description/3obj_recolor_tabletop_visual_matching_1/*
        - mani_skill2_real2sim/assets/descriptions/googlerobot_description/3obj_recolor_tabletop_visual_matching_2/*
        - mani_skill2_real2sim/assets/descriptions/googlerobot_description/3obj_recolor_cabinet_visual_matching_1/*
        - mani_skill2_real2sim/assets/descriptions/googlerobot_description/coarse_meshes/*
      overlay:
        - data/real_inpainting/google_coke_can_real_eval_1.png
      simpler_objects:
        - data/custom/info_pick_custom_v0.json
        - data/custom/models/opened_coke_can/*
        - data/custom/models/opened_pepsi_can/*
        - data/custom/models/opened_7up_can/*
        - data/custom/models/opened_sprite_can/*
        - data/custom/models/opened_fanta_can/*
        - data/custom/models/apple/*
        - data/custom/models/orange/*
        - data/custom/models/sponge/*
  elpis-lab/YCB_Dataset:
    commit: b7d8884aff05a801df77486fbc87ebdc7716b309
    license: MIT (models CC BY 4.0, ycbbenchmarks.com)
    groups:
      ycb:
        - ycb/{name}.urdf
        - ycb/{name}/*
    ycb_names: [pear, mustard_bottle, tomato_soup_can, banana, lemon, peach, plum, strawberry,
                potted_meat_can, tuna_fish_can, pudding_box, gelatin_box, sugar_box, master_chef_can,
                mug, bleach_cleanser]
