# SIMPLER's sponge: simpler-env/ManiSkill2_real2sim data/custom/models/sponge
model: sponge
prompt: sponge
kind: box
