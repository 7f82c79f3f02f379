"""Configuration: structured-config schemas, composition, validation, sweep expansion.

Hydra and OmegaConf are imported here and nowhere in lbexp.core.
"""
