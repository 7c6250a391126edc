"""The release controller: the fail-safe loop and its setup from an export (the policy it
applies is :mod:`gripnet.rules.policy`, shared with the offline evaluation)."""
