# The YCB lemon: elpis-lab/YCB_Dataset ycb/lemon (models CC BY 4.0, ycbbenchmarks.com)
prompt: lemon
kind: fruit
mass_kg: 0.029  # ycb/lemon.urdf <inertial><mass>
collision_fit: {tol_m: 0.002, tol_volume: 0.15}
