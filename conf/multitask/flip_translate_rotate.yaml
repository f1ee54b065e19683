# One hand for three tasks of the catalogue (python -m pipeline multitask=flip_translate_rotate):
# a box flipped over, a box carried along x, a sphere turned in place.
tasks: [vertical_flip, translate, sphere_rotate]
