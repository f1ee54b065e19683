# The hand comes from mechanism synthesis (the default). Reference hands replace it.
name: designed
kind: designed
# the DAG stage that provides this hand
stage: synthesis
