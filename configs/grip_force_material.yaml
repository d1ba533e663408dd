# SoftGrasp/GripForce-v0 experiment on material objects (docs/grip_force.md): grip_force.yaml
# with the material families train and unseen (E 50 kPa-1 MPa and 40 kPa-1.5 MPa) instead of
# their paper-mode twins; the reflex and residual settings are grip_force.yaml's, chosen on
# paper-mode training objects.
#   softgrasp-grip-eval --config configs/grip_force_material.yaml --out reports/grip_force_material
backend: particles
train_family: train
train_objects: 24          # oracle labels of the table, and the RL training pool
train_seed: 100
test_family: unseen
test_objects: 30
test_seed: 7
episode_seed: 1000         # episode i: seed episode_seed + i, the same for every controller
oracle_batch_size: 8
reflex:
  # Chosen on TRAIN-family objects only (never the unseen test objects) by the two-draw rule
  # fixed before it ran, on fresh draws (issue 16d, docs/grip_force.md):
  # `benchmarks/bench_grip_reflex.py --grid 16d --seed 600 --confirm 610:32` runs 120 settings
  # (with the refractory time and the squeeze switch) on 16 objects (seed 600); the 11 that
  # held all 16 meet 32 more (seed 610); the choice held every one of the 48, with the least
  # pooled median grip / min (1.54). boost_in_squeeze true and false tied exactly (1.538);
  # the grid's order (the default, true) broke the tie. The 16c choice (1.3 / 1.0 / 0.1, no
  # refractory time) held 15 of the first 16.
  grip_load_ratio: 1.5     # grip = ratio x shear / mu once the load is carried
  friction: 0.6            # the families' documented friction
  gain: 1.0                # slip event: + gain x W / (2 mu), decaying
  decay_s: 0.1
  feed_forward_scale: 1.0  # x the table's force through squeeze and lift
  slip_speed_m_s: 0.01
  refractory_s: 0.1        # slip within 0.1 s of a boost adds none (no stacked boosts)
  boost_in_squeeze: true
rl:
  algorithms: [PPO, SAC, TD3]
  total_timesteps: 10000
  bc_episodes: 20
  bc_epochs: 300
  # The policy's residual: on the slip reflex's command, multiplicative (F_reflex x exp(0.5 a)),
  # chosen by benchmarks/bench_grip_rl.py on 32 held-out TRAIN-family objects drawn fresh for
  # it (seed 700; never the unseen test objects), SAC in every variant, by the rule fixed
  # before it ran (held every object, then least median grip / min; issue 16d,
  # docs/grip_force.md): reflex/multiplicative 0.5 held 32/32 at 1.533, reflex/additive 0.5
  # 32/32 at 1.550, table/additive 1.5 (the earlier choice) 32/32 at 1.579; the reflex itself
  # 32/32 at 1.551.
  residual_base: reflex
  residual_form: multiplicative
  residual_scale: 0.5
  learning_rate: 0.0003
  gamma: 0.98
  seed: 0
