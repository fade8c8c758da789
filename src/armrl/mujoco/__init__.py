"""The arm and its surfaces in MuJoCo, an independent simulator: ``model`` writes the MJCF,
``plant`` steps it behind armrl's sensor interface, ``evaluate`` runs saved policies on it."""
