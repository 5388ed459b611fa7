# SIMPLER's opened sprite can: simpler-env/ManiSkill2_real2sim data/custom/models/opened_sprite_can
model: opened_sprite_can
prompt: sprite can
kind: can
rest_quat: [0.7071068, 0.7071068, 0.0, 0.0]  # standing (a can's long axis is model +y)
