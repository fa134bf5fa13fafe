"""The robot's sensing as its API reports it: foot forces, the stance detector, the
high-level state."""
