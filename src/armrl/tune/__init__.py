"""Hyperparameter search: ``armrl sweep`` on Optuna (``space`` reads SPACE.toml, ``sweep`` runs
the study's trials as ordinary training runs, ``report`` writes best.toml and report/)."""
