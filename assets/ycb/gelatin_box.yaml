# YCB object metadata (committed). The mesh comes from elpis-lab/YCB_Dataset (ycb/gelatin_box/), fetched into the cache.
name: gelatin_box
display_name: gelatin box
source: {repo: elpis-lab/YCB_Dataset, path: ycb/gelatin_box, license: CC BY 4.0 (ycbbenchmarks.com)}
scale: 1.0
mass_kg: 0.097          # from ycb/gelatin_box.urdf <inertial><mass>; density = mass / collision volume
collision: {tol_m: 0.002, tol_volume: 0.15}   # use the CoACD hulls only if they fit the visual mesh this well
