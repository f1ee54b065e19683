# The hand comes from mechanism synthesis (the default). Reference hands replace it.
name: designed
kind: designed
