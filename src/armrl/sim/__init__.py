"""The simulator: the arm's dynamics (eqs. 13-16), integrators, contact surfaces, disturbance
torques and the plants that step them in time. Knows nothing of controllers, learners or tasks."""
