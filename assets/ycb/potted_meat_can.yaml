# The YCB potted meat can: elpis-lab/YCB_Dataset ycb/potted_meat_can (models CC BY 4.0, ycbbenchmarks.com)
prompt: potted meat can
kind: can
mass_kg: 0.37  # ycb/potted_meat_can.urdf <inertial><mass>
collision_fit: {tol_m: 0.002, tol_volume: 0.15}
