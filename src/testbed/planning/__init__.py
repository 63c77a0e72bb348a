"""Planning for the rigid team: a lattice planner (the yardstick) and plan-following."""
