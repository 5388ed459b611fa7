# The YCB pudding box: elpis-lab/YCB_Dataset ycb/pudding_box (models CC BY 4.0, ycbbenchmarks.com)
prompt: pudding box
kind: box
mass_kg: 0.187  # ycb/pudding_box.urdf <inertial><mass>
collision_fit: {tol_m: 0.002, tol_volume: 0.15}
