"""Command-line tools of the runtime: cospeech-features, cospeech-generate, cospeech-bag."""
