"""Episodes: B teams run in lockstep, their time histories, and the metrics a user reads."""
