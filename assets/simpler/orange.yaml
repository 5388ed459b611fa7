# SIMPLER's orange: simpler-env/ManiSkill2_real2sim data/custom/models/orange
model: orange
prompt: orange
kind: fruit
