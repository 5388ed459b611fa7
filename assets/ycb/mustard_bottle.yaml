# The YCB mustard bottle: elpis-lab/YCB_Dataset ycb/mustard_bottle (models CC BY 4.0, ycbbenchmarks.com)
prompt: mustard bottle
kind: bottle
mass_kg: 0.603  # ycb/mustard_bottle.urdf <inertial><mass>
collision_fit: {tol_m: 0.002, tol_volume: 0.15}
target: {table_ii_column: 2, label: mustard}
