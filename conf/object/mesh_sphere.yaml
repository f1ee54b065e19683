# A triangle mesh loaded through open3d: a UV sphere of radius 40 mm (482 vertices), the
# same size as `sphere`, so analytic and mesh objects can be compared on one task.
name: mesh_sphere
shape: mesh
mesh: sphere_r40mm.ply
density: 500.0
