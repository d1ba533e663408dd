# The PyBullet experiment on material objects: bullet.yaml with the material families train
# and unseen (E 50 kPa-1 MPa and 40 kPa-1.5 MPa) instead of their paper-mode twins. Bullet's
# links get the k at which its network's D is the lattice's (envs/physics/bullet/stiffness.py),
# so both engines hold the same material. The exact schedule: the fast one is particles only.
# Every other setting is bullet.yaml's.
seed: 0
n_train_objects: 20
env:
  backend: bullet
  control_mode: force
  object_family: train         # materials: E 50 kPa-1 MPa (configs/objects/train.yaml)
  max_force_n: 10.0
  sensor_noise: 0.0
  observe_friction: false
  force_reference: coulomb # SqueezeLift-v1's reward, as the particle configs
  force_cost: 1.0
  # A 2.8x force ladder: the default 1.6x spans under 0.05 mm of a stiff Bullet box, where
  # the step response's creep reads 10-20% stiff (benchmarks/bench_bullet_d_truth.py).
  probe_forces_n: [0.5, 0.8, 1.1, 1.4]
oracle:
  batch_size: 1
  settings: {start_fraction: 0.6, growth: 1.3, max_force_n: 30.0, tol: 0.02}
table:
  mode: interpolate
  neighbours: 4
  safety_margin: 0.05
sb3:
  algorithm: td3
  action_mode: residual
  residual_scale: 0.5
  gamma: 0.0
  total_timesteps: 40       # every step is a Bullet probe and trial (~2 s)
  prefill: labels           # the labels, not extra Bullet trials, fill the replay buffer
  n_envs: 1
evaluate:
  objects: unseen              # materials: E 40 kPa-1.5 MPa
  n_objects: 12
  refine_rounds: 1
