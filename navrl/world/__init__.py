"""What a world is: the typed schema, the YAML loader and its checks, presets, tours."""
