"""The one frame rate: prosody, motion, the model and the trajectories all run at the paper's 20 fps."""

FRAME_RATE = 20.0                 # frames per second
FRAME_PERIOD = 1.0 / FRAME_RATE   # s
FRAME_NS = round(FRAME_PERIOD * 1e9)   # ns, for stamps
