"""Per-worker models without writing code: a registry of workers, each with a dataset of
their own demonstrations, versioned exports and a plain-language quality report."""
