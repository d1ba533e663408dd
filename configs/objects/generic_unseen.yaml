# The generic track's unseen catalogue (scored, never tuned on): generic_train.yaml's kinds
# of object in other shapes and arrangements, with its law ranges. Shares: one sixth each.
# What is new to a learner trained on generic_train:
# - foam_roll: the densifying foam as a cylinder;
# - ripe_tomato: the bruising fruit's laws on a heavier, larger fruit, sphere or ellipsoid;
# - plum_with_stone: a smaller stone fruit, a smaller stone;
# - two_layer_cake: two layers across the squeeze axis (in series), where the training
#   foam's lie along it (in parallel);
# - filled_pouch: a wall and its contents in a capsule;
# - dentable_roll: the dentable block as a cylinder.
# As in generic_train.yaml, every knee, ratio, yield strain, damage limit and region
# modulus is assumed; moduli, masses and friction follow the cited sources.
name: generic_unseen
nominal_friction: 0.6
sources:
  ycb: "Calli, Walsman, Singh, Srinivasa, Abbeel, Dollar (2015), Benchmarking in manipulation research using the Yale-CMU-Berkeley object and model set, IEEE Robotics & Automation Magazine 22(3):36-52: the masses of the set's objects"
  usda: "USDA FoodData Central, SR Legacy food portions (1 small / medium / large): masses of whole fruit"
  gibson_ashby: "Gibson & Ashby (1997), Cellular Solids: Structure and Properties, 2nd ed., Cambridge University Press: flexible polymer foams, moduli from about 10 kPa to 1 MPa; open-cell foams recover from large compressive strains"
  plum_firmness: "Research Institute of Pomology and Floriculture, Skierniewice (2003), Non-destructive, mechanical method for measurement of plums' firmness, International Agrophysics 17(4):199-206 (authors not recorded in the copy read): plums at the consumption stage have an apparent modulus of elasticity of 0.100-0.250 MPa (6 mm probe, 1 N)"
  savescu: "Savescu, Latash, Zatsiorsky (2008), A technique to determine friction at the fingertips, J Appl Biomech 24(1):43-50: skin friction from about 0.3 (silk) to 0.96 (sandpaper)"
  tomlinson: "Tomlinson, Lewis, Carre (2007), Review of the frictional properties of the finger-object contact when gripping, Proc IMechE J 221:841-850"
items:
  - {name: foam_roll, sources: [ycb, gibson_ashby, savescu], shapes: [cylinder],
     size_m: {low: 0.05, high: 0.08}, length_ratio: {low: 1.0, high: 1.5},
     mass_kg: {low: 0.04, high: 0.1},
     youngs_modulus_pa: {low: 1.0e+4, high: 3.0e+4, scale: log}, poisson_ratio: 0.3,
     stiffening_strain: {low: 0.003, high: 0.015}, stiffening_ratio: {low: 2.0, high: 5.0},
     friction: {low: 0.7, high: 1.0}, strain_limit: 0.5}
  # Mass and size: a small to a large tomato (usda).
  - {name: ripe_tomato, sources: [usda, plum_firmness, tomlinson], shapes: [sphere, ellipsoid],
     size_m: {low: 0.055, high: 0.075}, mass_kg: {low: 0.09, high: 0.18},
     youngs_modulus_pa: {low: 1.0e+5, high: 2.5e+5}, poisson_ratio: 0.3,
     stiffening_strain: {low: 0.003, high: 0.01}, stiffening_ratio: {low: 1.5, high: 3.0},
     yield_strain: {low: 0.08, high: 0.15}, friction: {low: 0.4, high: 0.7},
     strain_limit: {low: 0.02, high: 0.04}}
  # Mass and size: a plum (usda); the stone 35% of the diameter (assumed).
  - {name: plum_with_stone, sources: [usda, plum_firmness, savescu], shapes: [sphere],
     size_m: {low: 0.045, high: 0.06}, mass_kg: {low: 0.04, high: 0.07},
     youngs_modulus_pa: {low: 1.0e+5, high: 2.5e+5}, poisson_ratio: 0.3,
     friction: {low: 0.3, high: 0.6}, strain_limit: 0.1,
     regions: [{name: stone, kind: core, fraction: 0.35, rigid: true, density_kg_per_m3: 1200}]}
  # A sponge cake on a firmer base, lying on its side between the palms: the halves in
  # series along x (moduli within gibson_ashby's range, assumed for cake).
  - {name: two_layer_cake, sources: [ycb, gibson_ashby, savescu], shapes: [box],
     size_m: {low: 0.05, high: 0.08}, mass_kg: {low: 0.03, high: 0.08},
     youngs_modulus_pa: {low: 1.5e+4, high: 4.0e+4}, poisson_ratio: 0.3,
     friction: {low: 0.6, high: 0.9}, strain_limit: 0.3,
     regions: [{name: firm_layer, kind: layer, axis: x, from_fraction: 0.0,
                to_fraction: 0.5, youngs_modulus_pa: 2.0e+5}]}
  - {name: filled_pouch, sources: [ycb, savescu], shapes: [capsule],
     size_m: {low: 0.05, high: 0.08}, length_ratio: {low: 1.2, high: 1.8},
     mass_kg: {low: 0.1, high: 0.25}, youngs_modulus_pa: 3.0e+4, poisson_ratio: 0.3,
     friction: {low: 0.4, high: 0.7}, strain_limit: 0.2,
     regions: [{name: wall, kind: shell, thickness_fraction: 0.5, youngs_modulus_pa: 3.0e+5},
               {name: contents, kind: core, fraction: 0.5, youngs_modulus_pa: 3.0e+4,
                density_kg_per_m3: 1000}]}
  - {name: dentable_roll, sources: [ycb, gibson_ashby, savescu], shapes: [cylinder],
     size_m: {low: 0.05, high: 0.08}, length_ratio: {low: 1.0, high: 1.5},
     mass_kg: {low: 0.1, high: 0.3},
     youngs_modulus_pa: {low: 3.0e+4, high: 1.0e+5, scale: log}, poisson_ratio: 0.3,
     yield_strain: {low: 0.02, high: 0.05}, friction: {low: 0.5, high: 0.8},
     strain_limit: {low: 0.01, high: 0.03}}
