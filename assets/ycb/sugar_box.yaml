# The YCB sugar box: elpis-lab/YCB_Dataset ycb/sugar_box (models CC BY 4.0, ycbbenchmarks.com)
prompt: sugar box
kind: box
mass_kg: 0.514  # ycb/sugar_box.urdf <inertial><mass>
collision_fit: {tol_m: 0.002, tol_volume: 0.15}
