"""Mechanism synthesis (000, "Step 2"): the continuous synthesis problem lives in
``problem``; the stage (keyframes, design loop, hand files) builds on it."""
