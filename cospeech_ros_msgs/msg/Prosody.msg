# One 20 fps (50 ms) frame of prosody, as the gesture model consumes it.

# Number of entries in `features`.
uint8 FEATURE_COUNT = 6

# stamp: the centre of the 50 ms frame on the audio clock, i.e. the stream's first-sample stamp
# plus (seq + 0.5) * 50 ms. frame_id: copied from the audio.
std_msgs/Header header

# Frame index since the start of the current audio stream (0, 1, 2, ...). Consecutive frames of
# one stream differ by exactly 1; the count restarts at 0 when the stream is reset (gap, stamp
# jump or format change), so a consumer can see gaps and resets.
uint64 seq

# Fundamental frequency in Hz: the mean over the frame's voiced 5 ms samples (Praat
# autocorrelation pitch, 75-600 Hz); 0 when no sample of the frame is voiced.
float32 f0

# Intensity in dB re 20 uPa (Praat's convention: sample values are read as pascals), the mean
# over the frame's ten 5 ms samples.
float32 intensity

# True when at least half of the frame's ten 5 ms samples are voiced.
bool voiced

# The model's six input features, unscaled, in the model's input order:
# energy, d_energy, dd_energy, pitch, d_pitch, dd_pitch, where energy = max(log(intensity_dB) - 3, 0),
# pitch = max(log(f0 + 1) - 4, 0), and d_/dd_ are first/second differences per millisecond of the
# 5 ms series (the authors' definition), each averaged over the frame's ten 5 ms samples.
float32[6] features

# True on the stream's last frame: no frame seq + 1 follows, so a consumer emits what it holds
# back for lookahead at once. prosody_node sets it when the stream ends (the audio's own
# end_of_stream, audio that stopped, a gap, a format change); when every frame of the stream
# had left before it ended, the last frame comes again (the same seq) with the mark.
bool end_of_stream
