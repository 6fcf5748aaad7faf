"""The graph's nodes, one per file, each module named after its executable (its ``main``)."""
