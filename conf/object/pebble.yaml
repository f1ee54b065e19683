# A user's mesh: a sphere scaled to a 70 x 50 x 40 mm pebble, saved as OBJ in metres.
name: pebble
shape: mesh
mesh: pebble_35x25x20mm.obj
density: 1200.0
