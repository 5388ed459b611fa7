"""Constants of PhysX 4.1, SIMPLER's engine (SAPIEN 2.2.2), where its contact solver differs from PhysX 5.3's and
this project rebuilds the difference (``torsion.py``, ``slide_friction.py``)."""

# PxSceneDesc::frictionCorrelationDistance's default, which SAPIEN 2 keeps: a patch's second friction anchor must
# lie this far from its first (PhysX 5.3 takes any point 0.1 um away)
CORRELATION_DISTANCE = 0.025
# PXC_SAME_NORMAL: a friction patch is kept while its normal, held in both bodies, stays this close
SAME_NORMAL = 0.999
# the friction rows' bias (``frictionBiasScale``): 0.8 of a row's error per TGS substep (``invStepDt``: the physics
# step over the position iterations), so a row below its bound removes its whole error within a physics step
FRICTION_BIAS = 0.8
# a patch's first friction direction follows the bodies' relative tangential velocity once its square exceeds
# 1e-4 (``DyTGSContactPrep.cpp``); below it the direction is a fixed one of the normal's
SLIDE_SPEED = 0.01
