# Grasp quality of the floating plan alone (no hand: wrench-space measures and grasp forces,
# no joint torques): motion -> floating -> grasp_quality.
defaults:
  - default
  - _self_

stages:
  synthesis:
    enabled: false
  reference_hand:
    enabled: false
  whole_hand:
    enabled: false
  simulate:
    enabled: false
  grasp_quality:
    needs: [floating]
