# The YCB pear: elpis-lab/YCB_Dataset ycb/pear (models CC BY 4.0, ycbbenchmarks.com)
prompt: pear
kind: fruit
mass_kg: 0.049  # ycb/pear.urdf <inertial><mass>
collision_fit: {tol_m: 0.002, tol_volume: 0.15}
target: {table_ii_column: 1, label: pear}
