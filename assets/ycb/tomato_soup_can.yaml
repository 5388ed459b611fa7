# The YCB tomato soup can: elpis-lab/YCB_Dataset ycb/tomato_soup_can (models CC BY 4.0, ycbbenchmarks.com)
prompt: tomato soup can
kind: can
mass_kg: 0.349  # ycb/tomato_soup_can.urdf <inertial><mass>
collision_fit: {tol_m: 0.002, tol_volume: 0.15}
target: {table_ii_column: 3, label: tomato}
