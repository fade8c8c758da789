"""Training: the engine that runs any (task, agent) pair over seeds, its checkpoints, and the
policy files every run leaves."""
