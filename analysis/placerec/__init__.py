"""The place-recognition benchmark: camera front ends scored on pairs of views with known answers."""
