# No callbacks (no sweep report).
