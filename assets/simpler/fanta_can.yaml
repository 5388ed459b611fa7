# SIMPLER's opened fanta can: simpler-env/ManiSkill2_real2sim data/custom/models/opened_fanta_can
model: opened_fanta_can
prompt: fanta can
kind: can
rest_quat: [0.7071068, 0.7071068, 0.0, 0.0]  # standing (a can's long axis is model +y)
