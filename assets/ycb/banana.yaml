# YCB object metadata (committed). The mesh comes from elpis-lab/YCB_Dataset (ycb/banana/), fetched into the cache.
name: banana
display_name: banana
source: {repo: elpis-lab/YCB_Dataset, path: ycb/banana, license: CC BY 4.0 (ycbbenchmarks.com)}
scale: 1.0
mass_kg: 0.066          # from ycb/banana.urdf <inertial><mass>; density = mass / collision volume
collision: {tol_m: 0.002, tol_volume: 0.15}   # use the CoACD hulls only if they fit the visual mesh this well
