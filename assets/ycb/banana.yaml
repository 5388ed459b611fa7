# The YCB banana: elpis-lab/YCB_Dataset ycb/banana (models CC BY 4.0, ycbbenchmarks.com)
prompt: banana
kind: fruit
mass_kg: 0.066  # ycb/banana.urdf <inertial><mass>
collision_fit: {tol_m: 0.002, tol_volume: 0.15}
