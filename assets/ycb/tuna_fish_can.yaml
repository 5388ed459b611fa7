# YCB object metadata (committed). The mesh comes from elpis-lab/YCB_Dataset (ycb/tuna_fish_can/), fetched into the cache.
name: tuna_fish_can
display_name: tuna fish can
source: {repo: elpis-lab/YCB_Dataset, path: ycb/tuna_fish_can, license: CC BY 4.0 (ycbbenchmarks.com)}
scale: 1.0
mass_kg: 0.171          # from ycb/tuna_fish_can.urdf <inertial><mass>; density = mass / collision volume
collision: {tol_m: 0.002, tol_volume: 0.15}   # use the CoACD hulls only if they fit the visual mesh this well
