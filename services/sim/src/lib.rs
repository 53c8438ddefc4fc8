//! Simulated arm and pick-and-place task (rapier3d).
