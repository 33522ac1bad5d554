"""cospeech_ros: co-speech gestures for social robots (Wu et al., Electronics 2021)."""
