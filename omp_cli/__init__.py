"""The command-line tools, one per file, each module named after its command (shared: api)."""
