"""Platforms: the hardware error models under the discrete kernel.

``load_platform(name_or_path) -> Platform`` reads a bundled platform
(``ideal``, ``sim``, ``mica2``, ``topobo``, ``swarmbot``, ``icreate``) or a
user's TOML file; ``BUNDLED`` lists the bundled names.
"""

from .platform import BUNDLED, Platform, PlatformError, load_platform, parse_platform

__all__ = ["BUNDLED", "Platform", "PlatformError", "load_platform", "parse_platform"]
