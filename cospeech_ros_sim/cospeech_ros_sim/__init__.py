"""cospeech_ros without a robot: the simulated arm, RViz, videos, figures and the demos."""
