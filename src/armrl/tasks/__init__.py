"""Tasks: pure functional environments ``reset(params, key)`` / ``step(params, state, action)``."""
