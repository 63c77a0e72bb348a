"""The simulated world: the team layout, the MuJoCo scene, rotations and the physics backends."""
