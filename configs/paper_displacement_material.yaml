# The paper-displacement track on material objects: paper_displacement.yaml with the
# material families train and unseen (E 50 kPa-1 MPa and 40 kPa-1.5 MPa) instead of their
# paper-mode twins, at the fast schedule (envs/schedule.py, docs/fast_schedule.md). Margins
# and SB3 settings are paper_displacement.yaml's, chosen on training-family objects.
# As there: the palms are commanded in travel, and a grasp is scored by its steady squeeze
# force over F*.
seed: 0
n_train_objects: 200
env:
  backend: particles
  control_mode: displacement
  object_family: train         # materials: E 50 kPa-1 MPa (configs/objects/train.yaml)
  max_force_n: 10.0
  max_travel_m: 0.01         # each palm's travel at action +1, m
  schedule: fast           # the step and the holds within the accuracy budget; paper_displacement.yaml: exact
  sensor_noise: 0.0
  observe_friction: false
  force_reference: coulomb # SqueezeLift-v1's reward: force cost relative to the object's Coulomb force
  force_cost: 1.0          # optimum ~5% over F* for an agent that knows F* to +-2% (envs/squeeze_lift.py)
oracle:
  batch_size: 1
  settings: {start_fraction: 0.6, growth: 1.3, max_force_n: 30.0, max_travel_m: 0.02, tol: 0.02}
table:
  mode: interpolate
  neighbours: 4
  safety_margin: 0.10        # held-out success 96% on 80 training labels (benchmarks/bench_table_margin.py)
sb3:
  algorithm: td3
  action_mode: residual     # log-multiplier on the travel prior F_c(W) / 2D
  residual_scale: 0.5       # the policy reaches x0.61 ... x1.65 of the prior
  gamma: 0.0                # one-grasp episodes: Q is the expected one-step reward
  bc_alpha: 2.5             # TD3+BC; chosen on train-family objects (benchmarks/bench_sb3_algorithms.py, docs/sb3.md)
  total_timesteps: 3000
  train_weight_margin: 0.10 # RL trials lift 10% more weight; chosen on held-out train-family shapes (docs/sb3.md)
  force_margin: 0.10        # the table's margin
  n_envs: 2
supervised:
  safety_margin: 0.10        # the table's margin, for a like-for-like comparison
evaluate:
  objects: unseen              # materials: E 40 kPa-1.5 MPa
  n_objects: 150
  refine_rounds: 4
