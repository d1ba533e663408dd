# The quick experiment on material objects (docs/materials.md): quick.yaml with the
# material families train and unseen instead of their paper-mode twins, at the fast
# schedule (envs/schedule.py; within the accuracy budget of docs/fast_schedule.md).
seed: 0
n_train_objects: 40
env:
  backend: particles
  control_mode: force
  object_family: train         # materials: E 50 kPa-1 MPa (configs/objects/train.yaml)
  max_force_n: 10.0
  sensor_noise: 0.0
  observe_friction: false
  force_reference: coulomb # SqueezeLift-v1's reward: force cost relative to the object's Coulomb force
  force_cost: 1.0          # optimum ~5% over F* for an agent that knows F* to +-2% (envs/squeeze_lift.py)
  schedule: fast           # the step and the holds within the accuracy budget; quick.yaml: exact
oracle:
  batch_size: 1
  settings: {start_fraction: 0.6, growth: 1.3, max_force_n: 30.0, tol: 0.02}
table:
  mode: interpolate
  neighbours: 4
  safety_margin: 0.05
sb3:
  algorithm: td3
  action_mode: residual     # log-multiplier on the Coulomb prior from the measured weight
  residual_scale: 0.5       # the policy reaches x0.61 ... x1.65 of the prior
  gamma: 0.0                # one-grasp episodes: Q is the expected one-step reward
  total_timesteps: 300
  train_weight_margin: 0.10 # RL trials lift 10% more weight; chosen on held-out train-family shapes (docs/sb3.md)
  n_envs: 2
evaluate:
  objects: unseen              # materials: E 40 kPa-1.5 MPa
  n_objects: 30
  refine_rounds: 3
