# The egg of 002 (eq. 5.6 ff.): hemisphere of radius b below the equator, half-spheroid of
# semi-axis a above it (a = 40 mm, b = 25 mm). Object frame at the centre of mass, which is
# 3 (a - b) / 8 = 5.625 mm above the equator centre C_o along the egg axis.
name: egg
shape: egg
radius: 0.025
top_semi_axis: 0.040
density: 1030.0
