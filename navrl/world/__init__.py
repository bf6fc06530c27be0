"""What a world is: the typed schema, the YAML loader and its checks, presets, tours."""

from navrl.world.loader import apply_overrides, load_world, parse_world, world_to_dict
from navrl.world.schema import World

__all__ = ["World", "apply_overrides", "load_world", "parse_world", "world_to_dict"]
