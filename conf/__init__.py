"""gripnet's Hydra configs; the wheel ships this folder as the package ``gripnet.conf``."""
