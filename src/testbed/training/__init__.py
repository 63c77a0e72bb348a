"""Training: the fitness over scenarios, executors, and the genetic algorithm with checkpoints."""
