"""Path-following controllers of Alcalá et al. and the reference planner (pure computation)."""
