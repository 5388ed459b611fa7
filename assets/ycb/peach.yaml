# The YCB peach: elpis-lab/YCB_Dataset ycb/peach (models CC BY 4.0, ycbbenchmarks.com)
prompt: peach
kind: fruit
mass_kg: 0.033  # ycb/peach.urdf <inertial><mass>
collision_fit: {tol_m: 0.002, tol_volume: 0.15}
