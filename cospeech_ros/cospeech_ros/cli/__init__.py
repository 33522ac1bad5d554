"""Command-line tools (console_scripts)."""
