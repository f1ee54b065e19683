"""Mechanism synthesis (Hazard et al.): the continuous problem over finger bases, joint axes,
segment lengths and keyframe poses, its collision term, and the design loop that grows
joints; shared by the synthesis stage and the multi-task design."""
