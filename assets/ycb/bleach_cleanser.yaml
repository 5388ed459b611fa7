# The YCB bleach cleanser: elpis-lab/YCB_Dataset ycb/bleach_cleanser (models CC BY 4.0, ycbbenchmarks.com)
prompt: bleach cleanser
kind: bottle
mass_kg: 1.131  # ycb/bleach_cleanser.urdf <inertial><mass>
collision_fit: {tol_m: 0.002, tol_volume: 0.15}
distractor: false  # 25 cm tall: it reaches the arm's starting height
