# SIMPLER's apple: simpler-env/ManiSkill2_real2sim data/custom/models/apple
model: apple
prompt: apple
kind: fruit
