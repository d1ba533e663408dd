# The household track on items given in material terms: household.yaml with the catalogue
# household_train / household_unseen (a cited modulus or whole-object stiffness per item,
# docs/household_materials.md) instead of their paper-mode twins, at the fast schedule
# (envs/schedule.py, docs/fast_schedule.md). Margins and SB3 settings are household.yaml's,
# chosen on training-family objects.
# As there: friction 0.3-1.0 per object is probed, and every sensor reads with 2% noise.
seed: 0
n_train_objects: 200
env:
  backend: particles
  control_mode: force
  object_family: household_train         # materials: a cited E or target D per item
  max_force_n: 20.0
  schedule: fast           # the step and the holds within the accuracy budget; household.yaml: exact
  sensor_noise: 0.02         # 2% on weight, forces, D, extents and friction
  observe_friction: true
  force_reference: coulomb # SqueezeLift-v1's reward: force cost relative to the object's Coulomb force
  force_cost: 1.0          # optimum ~5% over F* for an agent that knows F* to +-2% (envs/squeeze_lift.py)
oracle:
  batch_size: 1
  settings: {start_fraction: 0.6, growth: 1.3, max_force_n: 60.0, tol: 0.02}
table:
  keys: [weight_n, deformability_n_per_m, extent_x_m, friction]
  mode: interpolate
  neighbours: 4
  safety_margin: 0.10        # held-out success 97% on 40 training labels (benchmarks/bench_table_margin.py)
sb3:
  algorithm: td3
  action_mode: residual     # log-multiplier on the Coulomb prior from W and the probed friction
  residual_scale: 0.5       # the policy reaches x0.61 ... x1.65 of the prior
  gamma: 0.0                # one-grasp episodes: Q is the expected one-step reward
  bc_alpha: 2.5             # TD3+BC; chosen on train-family objects (benchmarks/bench_sb3_algorithms.py, docs/sb3.md)
  total_timesteps: 3000
  train_weight_margin: 0.10 # RL trials lift 10% more weight; chosen on held-out train-family shapes (docs/sb3.md)
  force_margin: 0.10        # the table's margin: 2% sensor noise needs more than 5%
  n_envs: 2
supervised:
  safety_margin: 0.10        # the table's margin, for a like-for-like comparison
evaluate:
  objects: household_unseen              # materials: a cited E or target D per item
  n_objects: 150
  refine_rounds: 4
