std_msgs/Header header
audio_common_msgs/Audio audio
