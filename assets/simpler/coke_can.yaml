# SIMPLER's opened coke can: simpler-env/ManiSkill2_real2sim data/custom/models/opened_coke_can
model: opened_coke_can
prompt: coke can
kind: can
rest_quat: [0.7071068, 0.7071068, 0.0, 0.0]  # standing (a can's long axis is model +y)
