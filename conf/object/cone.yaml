# A user's mesh: open3d's cone (radius 30 mm, height 80 mm), saved as binary PLY in metres.
name: cone
shape: mesh
mesh: cone_r30mm_h80mm.ply
density: 600.0
