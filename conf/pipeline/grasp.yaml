# One grasp of the taxonomy (the grasp group, after Cutkosky's tree as 003 follows it), made
# by the human hand of 003: its fingers close by wrapping until each link touches the object
# or reaches its limits, then the grasp is analysed: contacts on every phalanx, epsilon and
# volume, force closure, the torques that hold the object, the pads' pressure
# (python -m pipeline pipeline=grasp grasp=power_sphere [hand.side=left];
#  every grasp: python -m pipeline -m pipeline=grasp 'grasp=glob(*)').
defaults:
  - override /hand@_global_.hand: human
  - override /grasp@_global_.grasp: power_sphere
  - _self_

stages:
  grasp:
    _target_: stages.grasp.run
    needs: []
    reads: [grasp, hand, stage.grasp]
    summary: [contacts, phalanges_touching, force_closure, epsilon, volume,
              torque_ratio_weight, pressure_peak_max]
objective: grasp.epsilon_exact
validators:
  - stages.lib.hands.validate.check_hand
  - stages.params.check_params
  - stages.params.check_grasp
