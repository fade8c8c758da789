"""armrl: reinforcement-learning control of robot manipulators (Song & Sun), in JAX.

Modules, bottom up: ``dynamics`` (eqs. 13-16), ``integrators``, ``surfaces`` (stiffness contact),
``disturbances``, ``plants`` (arm + surface + load + disturbance, stepped in time),
``controllers`` and ``simulation`` (closed-loop runs), ``cli`` (the ``armrl`` command).
Importing the package sets armrl's XLA option before JAX's first computation (``armrl.xla``).
"""

from armrl import forksafety as _forksafety
from armrl import xla as _xla  # noqa: F401

_forksafety.install()

__version__ = "0.1.0"
