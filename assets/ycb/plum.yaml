# The YCB plum: elpis-lab/YCB_Dataset ycb/plum (models CC BY 4.0, ycbbenchmarks.com)
prompt: plum
kind: fruit
mass_kg: 0.025  # ycb/plum.urdf <inertial><mass>
collision_fit: {tol_m: 0.002, tol_volume: 0.15}
