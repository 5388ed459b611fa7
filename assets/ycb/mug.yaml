# The YCB mug: elpis-lab/YCB_Dataset ycb/mug (models CC BY 4.0, ycbbenchmarks.com)
prompt: mug
kind: mug
mass_kg: 0.118  # ycb/mug.urdf <inertial><mass>
collision_fit: {tol_m: 0.002, tol_volume: 0.15}
