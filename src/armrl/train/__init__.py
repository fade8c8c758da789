"""Training: the engine that runs any (task, agent) pair over seeds, its checkpoints, and every
training loop (``srv_force``, ``srv_tracking``, ``blocks``, ``td_tracking``, ``iterations``)."""
