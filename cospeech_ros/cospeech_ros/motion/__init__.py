"""The model's 11-joint upper-body skeleton."""
