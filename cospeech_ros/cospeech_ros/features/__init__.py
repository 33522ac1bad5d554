"""Prosodic features: audio I/O, the authors' offline extractor and the streaming extractor."""
