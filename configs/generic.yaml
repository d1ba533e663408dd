# The generic track: objects that stiffen, yield or hold regions of their own material
# (configs/objects/generic_train.yaml, generic_unseen.yaml; docs/generic_objects.md),
# through the paper-displacement track's rig: the palms are commanded in travel, a grasp is
# scored by its steady squeeze force over F*. The probe presses on to 10% of the width and
# reads two slopes (probe_curve_strain); this config's table and supervised regressor use
# the linear key, (weight, D, extent) and the paper's observation, and generic_curve.yaml
# the same labels with the two slopes added. Margins and SB3 settings are
# paper_displacement_material.yaml's, chosen on that track's training objects and not
# chosen again here.
seed: 0
n_train_objects: 120
env:
  backend: particles
  control_mode: displacement
  object_family: generic_train
  max_force_n: 10.0
  max_travel_m: 0.01         # each palm's travel at action +1, m
  schedule: fast           # the step and the holds within the accuracy budget
  probe_curve_strain: 0.1  # the probe's curve stage: two slopes beside D
  sensor_noise: 0.0
  observe_friction: false
  force_reference: coulomb
  force_cost: 1.0
trial:
  release_settle_s: 0.3   # a yielding object is lowered, released and settles 0.3 s; crushed
                          # judges the squeeze strain it keeps (envs/rig/trial.py)
oracle:
  batch_size: 1
  settings: {start_fraction: 0.6, growth: 1.3, max_force_n: 30.0, max_travel_m: 0.02, tol: 0.02}
table:
  keys: [weight_n, deformability_n_per_m, extent_x_m]   # the linear key
  mode: interpolate
  neighbours: 4
  safety_margin: 0.10
sb3:
  algorithm: td3
  action_mode: residual     # log-multiplier on the travel prior F_c(W) / 2D
  residual_scale: 0.5
  gamma: 0.0
  bc_alpha: 2.5
  total_timesteps: 3000
  train_weight_margin: 0.10
  force_margin: 0.10
  n_envs: 2
supervised:
  safety_margin: 0.10
  features: [weight_n, deformability_n_per_m, damping_n_s_per_m, extent_x_m, extent_y_m,
             extent_z_m, probe_force_0_n, probe_force_1_n, probe_force_2_n, probe_force_3_n,
             probe_compression_m]   # the paper's observation, without the two slopes
evaluate:
  objects: generic_unseen
  n_objects: 60
  refine_rounds: 4
