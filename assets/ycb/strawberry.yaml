# The YCB strawberry: elpis-lab/YCB_Dataset ycb/strawberry (models CC BY 4.0, ycbbenchmarks.com)
prompt: strawberry
kind: fruit
mass_kg: 0.018  # ycb/strawberry.urdf <inertial><mass>
collision_fit: {tol_m: 0.002, tol_volume: 0.15}
