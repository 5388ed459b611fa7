# Privileged oracle: reads the target's pose from the simulator state and grasps and lifts it.
# It shows that every episode is solvable; it is the default policy of `ood-bench run`.
name: scripted
display_name: Scripted oracle
description: privileged scripted grasp-and-lift policy (reads simulator state)
adapter: scripted
extra: null                       # no extra: part of the base install
checkpoint: null                  # nothing to load
