# @package _global_
# 000 "Draw triangle": a pencil held from above draws a triangle on a table (ceTracking).
defaults:
  - override /object: pencil

task:
  name: draw_triangle
  description: the pencil tip traces a triangle of 30 mm sides on the table
  table: {height: 0.0, mu: 0.3}
  start: {pos: [0.0, 0.0, 0.074], rpy_deg: [0.0, 0.0, 0.0]}
  ce_point: [0.0, 0.0, -0.074]
  motion:
    - type: ee_path
      duration: 3.0
      points: [[0.03, 0.0, 0.0], [0.015, 0.025981, 0.0], [0.0, 0.0, 0.0]]
    - {type: hold, duration: 0.25}
  contacts:
    - [0.004, 0.0, 0.03]
    - [-0.002, 0.0034641, 0.03]
    - [-0.002, -0.0034641, 0.03]
  environment_contacts:
    - [0.0, 0.0, -0.074]
  base: {pos: [0.0, 0.0, 0.2], rpy_deg: [180.0, 0.0, 0.0], radius: 0.04}
