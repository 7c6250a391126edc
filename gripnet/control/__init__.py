"""The release controller: policy (shared with evaluation), the fail-safe loop, virtual trials."""
