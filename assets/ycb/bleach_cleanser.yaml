# YCB object metadata (committed). The mesh comes from elpis-lab/YCB_Dataset (ycb/bleach_cleanser/), fetched into the cache.
name: bleach_cleanser
display_name: bleach cleanser
source: {repo: elpis-lab/YCB_Dataset, path: ycb/bleach_cleanser, license: CC BY 4.0 (ycbbenchmarks.com)}
scale: 1.0
mass_kg: 1.131          # from ycb/bleach_cleanser.urdf <inertial><mass>; density = mass / collision volume
collision: {tol_m: 0.002, tol_volume: 0.15}   # use the CoACD hulls only if they fit the visual mesh this well
