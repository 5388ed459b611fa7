# SIMPLER's opened 7up can: simpler-env/ManiSkill2_real2sim data/custom/models/opened_7up_can
model: opened_7up_can
prompt: 7up can
kind: can
rest_quat: [0.7071068, 0.7071068, 0.0, 0.0]  # standing (a can's long axis is model +y)
