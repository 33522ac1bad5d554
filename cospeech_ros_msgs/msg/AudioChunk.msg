# A chunk of interleaved PCM audio, exactly as it was captured or synthesised.
# Consecutive chunks of one stream are contiguous: the next chunk's stamp is this stamp plus
# (samples per channel / sample_rate). A gap, a jump or a format change starts a new stream.

# PCM sample encodings (all little-endian, interleaved by channel).
string ENCODING_S16LE = "S16LE"  # signed 16-bit integer, full scale 32768
string ENCODING_S32LE = "S32LE"  # signed 32-bit integer, full scale 2147483648
string ENCODING_F32LE = "F32LE"  # IEEE 754 float32, full scale 1.0

# stamp: capture time of the first sample in this chunk, on the audio clock (the clock the
# prosody and gestures are stamped on). frame_id: the audio source (microphone, TTS engine).
std_msgs/Header header

# Samples per second per channel, in Hz (e.g. 16000, 22050, 48000). Must be > 0.
uint32 sample_rate

# Number of interleaved channels (1 = mono). Multichannel audio is mixed down to mono.
uint8 channels

# One of the ENCODING_* constants above.
string encoding

# Interleaved samples: byte offset of sample i of channel c is (i * channels + c) * bytes_per_sample.
# The length must be a multiple of channels * bytes_per_sample.
uint8[] data

# True on a stream's last chunk: its source sends no more of this stream (a speech synthesiser
# at the end of an utterance), so a consumer ends the stream at once instead of waiting for the
# audio to stop. A microphone leaves it false; a gap in the stamps still ends a stream.
bool end_of_stream
