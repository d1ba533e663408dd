# Three objects that are not one homogeneous material: the YAML form of regions
# (envs/model/generic/regions.py). Each item is a family as in the household catalogue,
# plus a list of regions every drawn object holds: a core (the object's own shape at a
# fraction of its extents, optionally off-centre), a shell (a wall of a fraction of each
# half-extent) or a layer (a slab across an axis, from_fraction to to_fraction of that
# extent from its - face). A region is made of youngs_modulus_pa or rigid: true, and may
# name a retardation_time_s and a density_kg_per_m3; the object's own material fills the
# rest and takes what the regions' densities leave of mass_kg.
# Where a figure has no source it says so; these are examples of the form, not a track.
name: generic_examples
nominal_friction: 0.6
sources:
  usda: "USDA FoodData Central, SR Legacy food portions (1 small / medium / large): masses of whole fruit"
  plum_firmness: "Research Institute of Pomology and Floriculture, Skierniewice (2003), Non-destructive, mechanical method for measurement of plums' firmness, International Agrophysics 17(4):199-206 (authors not recorded in the copy read): plums at the consumption stage have an apparent modulus of elasticity of 0.100-0.250 MPa (6 mm probe, 1 N)"
  gibson_ashby: "Gibson & Ashby (1997), Cellular Solids: Structure and Properties, 2nd ed., Cambridge University Press: flexible polymer foams, moduli from about 10 kPa to 1 MPa; open-cell foams recover from large compressive strains"
  ycb: "Calli, Walsman, Singh, Srinivasa, Abbeel, Dollar (2015), Benchmarking in manipulation research using the Yale-CMU-Berkeley object and model set, IEEE Robotics & Automation Magazine 22(3):36-52: the masses of the set's objects"
  savescu: "Savescu, Latash, Zatsiorsky (2008), A technique to determine friction at the fingertips, J Appl Biomech 24(1):43-50: skin friction from about 0.3 (silk) to 0.96 (sandpaper)"
items:
  # A peach: mass from usda (a small to a large peach, 130-175 g); flesh from plum_firmness
  # (no peach figure was read: the plum's, a stone fruit's). The stone: rigid, 40% of the
  # diameter, 1,200 kg/m3 (no source read: a dry wood-like endocarp, assumed).
  - {name: peach_with_stone, sources: [usda, plum_firmness, savescu], shapes: [sphere],
     size_m: {low: 0.065, high: 0.075}, mass_kg: {low: 0.13, high: 0.175},
     youngs_modulus_pa: {low: 1.0e+5, high: 2.5e+5}, poisson_ratio: 0.3,
     friction: {low: 0.5, high: 0.8}, strain_limit: 0.1,
     regions: [{name: stone, kind: core, fraction: 0.4, rigid: true, density_kg_per_m3: 1200}]}
  # A filled squeeze bottle, squat (a jar): a cylinder whose wall (20% of the radius at the
  # lattice's resolution) is 10x stiffer than its contents; the contents are 1,000 kg/m3 (water) and
  # the wall takes the rest of the mass. No source read for either modulus: a thin plastic
  # wall smeared over one lattice layer, and a fill whose E stands for the support a closed
  # liquid gives; both assumed.
  - {name: filled_bottle, sources: [ycb, savescu], shapes: [cylinder],
     size_m: {low: 0.05, high: 0.08}, length_ratio: {low: 1.0, high: 1.5},
     mass_kg: {low: 0.15, high: 0.3}, youngs_modulus_pa: 5.0e+4, poisson_ratio: 0.3,
     friction: {low: 0.4, high: 0.7}, strain_limit: 0.2,
     regions: [{name: wall, kind: shell, thickness_fraction: 0.2, youngs_modulus_pa: 5.0e+5},
               {name: contents, kind: core, fraction: 0.8, youngs_modulus_pa: 5.0e+4,
                density_kg_per_m3: 1000}]}
  # A kitchen sponge with a scouring layer on top: foam from gibson_ashby's soft decade; the
  # scouring quarter 10x stiffer (no measurement read: a dense non-woven pad, assumed).
  - {name: layered_sponge, sources: [ycb, gibson_ashby, savescu], shapes: [box],
     size_m: {low: 0.04, high: 0.07}, mass_kg: {low: 0.008, high: 0.015},
     youngs_modulus_pa: {low: 2.0e+4, high: 5.0e+4}, poisson_ratio: 0.3,
     friction: {low: 0.7, high: 1.0}, strain_limit: 0.5,
     regions: [{name: scouring_pad, kind: layer, axis: z, from_fraction: 0.75,
                to_fraction: 1.0, youngs_modulus_pa: 3.0e+5}]}
