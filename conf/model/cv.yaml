# Constant velocity + action persistence: the reference every model must beat (loki_exp.models.cv).
# k = how many of the last observed velocities are averaged, per agent type (chosen on validation,
# docs/running.md "The constant-velocity reference").
_target_: loki_exp.models.cv.ConstantVelocity
k_vehicle: 1
k_pedestrian: 5
