# YCB object metadata (committed). The mesh comes from elpis-lab/YCB_Dataset (ycb/mustard_bottle/), fetched into the cache.
name: mustard_bottle
display_name: mustard bottle
source: {repo: elpis-lab/YCB_Dataset, path: ycb/mustard_bottle, license: CC BY 4.0 (ycbbenchmarks.com)}
scale: 1.0
mass_kg: 0.603          # from ycb/mustard_bottle.urdf <inertial><mass>; density = mass / collision volume
collision: {tol_m: 0.002, tol_volume: 0.15}   # use the CoACD hulls only if they fit the visual mesh this well
