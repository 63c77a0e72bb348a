"""An elitist GA with DEAP operators, adaptive feasible mutation and exact checkpoint/resume."""
