# Object catalogue: every object an episode can contain, by catalogue id.
# source simpler: SIMPLER's model (simpler-env/ManiSkill2_real2sim data/custom/models/<model>); bbox and density
#   come from its info_pick_custom_v0.json, collision from collision.obj (convex parts), visual textured.dae.
# source ycb: a YCB scan prepared by `ood-bench assets prepare` (centred, fitted hulls; assets/ycb/<model>.yaml).
# prompt: the object's name in "pick <prompt>" (SIMPLER's rule: model id split on '_', words such as 'opened'
#   dropped, joined with spaces; YCB ids the same way).
# rest_quat: the pose (wxyz) the object is dropped in when it is a distractor (default identity); SIMPLER's cans
#   stand (their long axis is model +y), as in SIMPLER's 'upright' orientation.
# distractor: false keeps an object out of the distractor layouts (default true; the targets never are).
# Physical material and damping are SIMPLER's for every object: friction 0.5/0.5, restitution 0,
# linear/angular damping 0.1.
physics: {static_friction: 0.5, dynamic_friction: 0.5, restitution: 0.0, linear_damping: 0.1, angular_damping: 0.1}
objects:
  coke_can:        {source: simpler, model: opened_coke_can,   prompt: coke can,   kind: can, rest_quat: [0.7071068, 0.7071068, 0.0, 0.0]}
  pepsi_can:       {source: simpler, model: opened_pepsi_can,  prompt: pepsi can,  kind: can, rest_quat: [0.7071068, 0.7071068, 0.0, 0.0]}
  7up_can:         {source: simpler, model: opened_7up_can,    prompt: 7up can,    kind: can, rest_quat: [0.7071068, 0.7071068, 0.0, 0.0]}
  sprite_can:      {source: simpler, model: opened_sprite_can, prompt: sprite can, kind: can, rest_quat: [0.7071068, 0.7071068, 0.0, 0.0]}
  fanta_can:       {source: simpler, model: opened_fanta_can,  prompt: fanta can,  kind: can, rest_quat: [0.7071068, 0.7071068, 0.0, 0.0]}
  apple:           {source: simpler, model: apple,             prompt: apple,      kind: fruit}
  orange:          {source: simpler, model: orange,            prompt: orange,     kind: fruit}
  sponge:          {source: simpler, model: sponge,            prompt: sponge,     kind: box}
  pear:            {source: ycb, model: pear,            prompt: pear,            kind: fruit}
  mustard_bottle:  {source: ycb, model: mustard_bottle,  prompt: mustard bottle,  kind: bottle}
  tomato_soup_can: {source: ycb, model: tomato_soup_can, prompt: tomato soup can, kind: can}
  banana:          {source: ycb, model: banana,          prompt: banana,          kind: fruit}
  lemon:           {source: ycb, model: lemon,           prompt: lemon,           kind: fruit}
  peach:           {source: ycb, model: peach,           prompt: peach,           kind: fruit}
  plum:            {source: ycb, model: plum,            prompt: plum,            kind: fruit}
  strawberry:      {source: ycb, model: strawberry,      prompt: strawberry,      kind: fruit}
  potted_meat_can: {source: ycb, model: potted_meat_can, prompt: potted meat can, kind: can}
  tuna_fish_can:   {source: ycb, model: tuna_fish_can,   prompt: tuna fish can,   kind: can}
  pudding_box:     {source: ycb, model: pudding_box,     prompt: pudding box,     kind: box}
  gelatin_box:     {source: ycb, model: gelatin_box,     prompt: gelatin box,     kind: box}
  sugar_box:       {source: ycb, model: sugar_box,       prompt: sugar box,       kind: box}
  master_chef_can: {source: ycb, model: master_chef_can, prompt: master chef can, kind: can}
  mug:             {source: ycb, model: mug,             prompt: mug,             kind: mug}
  bleach_cleanser: {source: ycb, model: bleach_cleanser, prompt: bleach cleanser, kind: bottle,
                    distractor: false}  # 25 cm tall: reaches the arm's starting height
