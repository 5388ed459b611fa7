# YCB object metadata (committed). The mesh comes from elpis-lab/YCB_Dataset (ycb/plum/), fetched into the cache.
name: plum
display_name: plum
source: {repo: elpis-lab/YCB_Dataset, path: ycb/plum, license: CC BY 4.0 (ycbbenchmarks.com)}
scale: 1.0
mass_kg: 0.025          # from ycb/plum.urdf <inertial><mass>; density = mass / collision volume
collision: {tol_m: 0.002, tol_volume: 0.15}   # use the CoACD hulls only if they fit the visual mesh this well
