"""Command-line tools of the lab: prepare, train, select, evaluate, synth-corpus, import-authors-model."""
