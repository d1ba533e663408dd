# Objects of a shape no family trains on: a pear-shaped trimesh mesh at three stiffnesses.
# mesh_path is relative to this file.
objects:
  - {shape: mesh, mesh_path: meshes/pear.obj, size_m: [0.05, 0.05, 0.06], mass_kg: 0.12,
     spring_stiffness_n_per_m: 400.0, spring_damping_n_s_per_m: 0.05, friction: 0.6}
  - {shape: mesh, mesh_path: meshes/pear.obj, size_m: [0.05, 0.05, 0.06], mass_kg: 0.12,
     spring_stiffness_n_per_m: 1000.0, spring_damping_n_s_per_m: 0.05, friction: 0.6}
  - {shape: mesh, mesh_path: meshes/pear.obj, size_m: [0.06, 0.06, 0.07], mass_kg: 0.2,
     spring_stiffness_n_per_m: 2000.0, spring_damping_n_s_per_m: 0.05, friction: 0.6}
