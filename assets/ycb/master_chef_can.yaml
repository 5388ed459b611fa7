# The YCB master chef can: elpis-lab/YCB_Dataset ycb/master_chef_can (models CC BY 4.0, ycbbenchmarks.com)
prompt: master chef can
kind: can
mass_kg: 0.414  # ycb/master_chef_can.urdf <inertial><mass>
collision_fit: {tol_m: 0.002, tol_volume: 0.15}
