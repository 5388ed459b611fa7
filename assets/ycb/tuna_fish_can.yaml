# The YCB tuna fish can: elpis-lab/YCB_Dataset ycb/tuna_fish_can (models CC BY 4.0, ycbbenchmarks.com)
prompt: tuna fish can
kind: can
mass_kg: 0.171  # ycb/tuna_fish_can.urdf <inertial><mass>
collision_fit: {tol_m: 0.002, tol_volume: 0.15}
