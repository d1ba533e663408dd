# The generic track's training catalogue: items that are not one linear elastic material
# (docs/generic_objects.md). Each is a family as in the household catalogue, in the
# material mode, with what makes it generic:
# - springs that stiffen past a knee (stiffening_strain, stiffening_ratio: a foam that
#   densifies, fruit flesh with a J-shaped curve), drawn per object;
# - springs that yield (yield_strain, drawn): a bruise; for these items strain_limit is the
#   damage limit, the largest permanent strain a grasp may leave (spring_laws.py);
# - regions of their own material (a stone, a wall and its contents, a scouring layer),
#   fixed per item (regions.py).
# Shares: one sixth each; two of six items stiffen, two yield (one of them also
# stiffens), three have regions, one of them a rigid core.
# No source read gives a force-deflection curve of these items or a yield strain: every
# knee, ratio and yield strain is assumed, within the strain a grasp of the item reaches
# (0.3-3% of its width), so that the curve matters at the grasp. Moduli, masses and
# friction are the household catalogue's sources. A region's modulus without a source says
# so (as in generic_examples.yaml).
name: generic_train
nominal_friction: 0.6
sources:
  ycb: "Calli, Walsman, Singh, Srinivasa, Abbeel, Dollar (2015), Benchmarking in manipulation research using the Yale-CMU-Berkeley object and model set, IEEE Robotics & Automation Magazine 22(3):36-52: the masses of the set's objects"
  usda: "USDA FoodData Central, SR Legacy food portions (1 small / medium / large): masses of whole fruit"
  gibson_ashby: "Gibson & Ashby (1997), Cellular Solids: Structure and Properties, 2nd ed., Cambridge University Press: flexible polymer foams, moduli from about 10 kPa to 1 MPa; open-cell foams recover from large compressive strains"
  plum_firmness: "Research Institute of Pomology and Floriculture, Skierniewice (2003), Non-destructive, mechanical method for measurement of plums' firmness, International Agrophysics 17(4):199-206 (authors not recorded in the copy read): plums at the consumption stage have an apparent modulus of elasticity of 0.100-0.250 MPa (6 mm probe, 1 N)"
  savescu: "Savescu, Latash, Zatsiorsky (2008), A technique to determine friction at the fingertips, J Appl Biomech 24(1):43-50: skin friction from about 0.3 (silk) to 0.96 (sandpaper)"
  tomlinson: "Tomlinson, Lewis, Carre (2007), Review of the frictional properties of the finger-object contact when gripping, Proc IMechE J 221:841-850"
items:
  # A foam block that densifies: the softest of gibson_ashby's flexible foams, heavier than
  # the sponge (a damp or filled block: mass assumed); knee and ratio assumed.
  # strain_limit 0.5: a foam recovers from it (gibson_ashby).
  - {name: densifying_foam, sources: [ycb, gibson_ashby, savescu], shapes: [box],
     size_m: {low: 0.05, high: 0.08}, mass_kg: {low: 0.04, high: 0.1},
     youngs_modulus_pa: {low: 1.0e+4, high: 3.0e+4, scale: log}, poisson_ratio: 0.3,
     stiffening_strain: {low: 0.003, high: 0.015}, stiffening_ratio: {low: 2.0, high: 5.0},
     friction: {low: 0.7, high: 1.0}, strain_limit: 0.5}
  # Firm fruit flesh (plum_firmness's moduli) that stiffens and bruises: a knee, a ratio and
  # a yield strain assumed (the springs at the palms strain several times the mean); the
  # damage limit, 2-4% of permanent strain, assumed.
  - {name: bruising_fruit, sources: [usda, plum_firmness, tomlinson], shapes: [sphere],
     size_m: {low: 0.05, high: 0.065}, mass_kg: {low: 0.06, high: 0.15},
     youngs_modulus_pa: {low: 1.0e+5, high: 2.5e+5}, poisson_ratio: 0.3,
     stiffening_strain: {low: 0.003, high: 0.01}, stiffening_ratio: {low: 1.5, high: 3.0},
     yield_strain: {low: 0.08, high: 0.15}, friction: {low: 0.4, high: 0.7},
     strain_limit: {low: 0.02, high: 0.04}}
  # generic_examples.yaml's peach: the flesh from plum_firmness, a rigid stone of 40% of the
  # diameter at 1,200 kg/m3 (assumed).
  - {name: peach_with_stone, sources: [usda, plum_firmness, savescu], shapes: [sphere],
     size_m: {low: 0.065, high: 0.075}, mass_kg: {low: 0.13, high: 0.175},
     youngs_modulus_pa: {low: 1.0e+5, high: 2.5e+5}, poisson_ratio: 0.3,
     friction: {low: 0.5, high: 0.8}, strain_limit: 0.1,
     regions: [{name: stone, kind: core, fraction: 0.4, rigid: true, density_kg_per_m3: 1200}]}
  # A dual-density foam (a topper on a firm base): two halves, the lower 10x stiffer
  # (assumed), both within gibson_ashby's range. Halves, not the examples' scouring quarter:
  # the lattice gives the thinnest region two cells, and a quarter needs 4x the particles.
  - {name: dual_density_foam, sources: [ycb, gibson_ashby, savescu], shapes: [box],
     size_m: {low: 0.05, high: 0.08}, mass_kg: {low: 0.02, high: 0.05},
     youngs_modulus_pa: {low: 1.5e+4, high: 4.0e+4}, poisson_ratio: 0.3,
     friction: {low: 0.7, high: 1.0}, strain_limit: 0.5,
     regions: [{name: firm_base, kind: layer, axis: z, from_fraction: 0.0,
                to_fraction: 0.5, youngs_modulus_pa: 3.0e+5}]}
  # A filled jar: generic_examples.yaml's bottle with a thick wall, 10x stiffer than its
  # contents of water's density (both moduli assumed). Half the radius, not the example's
  # fifth: a fifth gives the lattice ~900 particles, a half ~100.
  - {name: filled_jar, sources: [ycb, savescu], shapes: [cylinder],
     size_m: {low: 0.05, high: 0.08}, length_ratio: {low: 1.0, high: 1.5},
     mass_kg: {low: 0.15, high: 0.3}, youngs_modulus_pa: 5.0e+4, poisson_ratio: 0.3,
     friction: {low: 0.4, high: 0.7}, strain_limit: 0.2,
     regions: [{name: wall, kind: shell, thickness_fraction: 0.5, youngs_modulus_pa: 5.0e+5},
               {name: contents, kind: core, fraction: 0.5, youngs_modulus_pa: 5.0e+4,
                density_kg_per_m3: 1000}]}
  # A soft cheese or tofu block that keeps a dent: gibson_ashby's soft decade stands in for
  # its modulus (no measurement read); yield strain and damage limit assumed.
  - {name: dentable_block, sources: [ycb, gibson_ashby, savescu], shapes: [box],
     size_m: {low: 0.05, high: 0.08}, mass_kg: {low: 0.1, high: 0.3},
     youngs_modulus_pa: {low: 3.0e+4, high: 1.0e+5, scale: log}, poisson_ratio: 0.3,
     yield_strain: {low: 0.02, high: 0.05}, friction: {low: 0.5, high: 0.8},
     strain_limit: {low: 0.01, high: 0.03}}
