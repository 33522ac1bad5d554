"""Streaming generation: sliding windows over incoming prosody, blended into continuous motion."""
