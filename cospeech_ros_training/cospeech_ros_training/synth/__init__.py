"""A co-speech benchmark with a known answer: synthetic speech and procedurally gestured motion."""
