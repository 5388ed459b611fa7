# Named suites and the episode grids they expand into. Episode ids are stable: <suite>/<NNN> for the coke-can
# suites and <setting>/<target>/<NNN> for the OOD settings, numbered robot texture outer, then x, then y
# (x outer, y inner as in SIMPLER's scripts, one run per robot texture).
grids:
  simpler_5x5: {x: [-0.35, -0.12, 5], y: [-0.02, 0.42, 5]}   # SIMPLER visual matching (np.linspace)
  ood_3x3: {x: [-0.35, -0.12, 3], y: [-0.02, 0.42, 3]}       # ReVLA OOD settings
robot_textures: [none, recolor_tabletop_visual_matching_1, recolor_tabletop_visual_matching_2,
                 recolor_cabinet_visual_matching_1]
# Resting pose of each OOD target when dropped (quaternion wxyz in the prepared mesh frame). The YCB scans
# are in the turntable frame, z up: the identity is each object's canonical resting pose (the pear lies on
# its side, the mustard bottle and the soup can stand); tests check that each settles without tipping.
ood_targets:
  pear: {quat: [1.0, 0.0, 0.0, 0.0], pose: canonical (lying on its side)}
  mustard_bottle: {quat: [1.0, 0.0, 0.0, 0.0], pose: canonical (standing)}
  tomato_soup_can: {quat: [1.0, 0.0, 0.0, 0.0], pose: canonical (standing)}
suites:
  horizontal: {kind: coke_can, orientation: horizontal, grid: simpler_5x5, table: I}
  vertical: {kind: coke_can, orientation: vertical, grid: simpler_5x5, table: I}
  standing: {kind: coke_can, orientation: standing, grid: simpler_5x5, table: I}
  single: {kind: ood, setting: single, targets: [pear, mustard_bottle, tomato_soup_can], grid: ood_3x3, table: II}
  distractor: {kind: ood, setting: distractor, targets: [pear, mustard_bottle, tomato_soup_can], grid: ood_3x3,
               layouts: distractor_layouts.json, table: II}
groups:  # suites made of suites
  coke_can: [horizontal, vertical, standing]
  ood: [single, distractor]
  all: [horizontal, vertical, standing, single, distractor]
