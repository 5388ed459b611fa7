# The YCB gelatin box: elpis-lab/YCB_Dataset ycb/gelatin_box (models CC BY 4.0, ycbbenchmarks.com)
prompt: gelatin box
kind: box
mass_kg: 0.097  # ycb/gelatin_box.urdf <inertial><mass>
collision_fit: {tol_m: 0.002, tol_volume: 0.15}
