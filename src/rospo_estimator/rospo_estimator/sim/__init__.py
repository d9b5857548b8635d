"""A simulated ROSPO platform that knows the truth, and the scenarios taken from the thesis."""
