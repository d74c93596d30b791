"""Where normalised surface meshes are cached on disk, shared by `edem run` and `edem validate`."""

from __future__ import annotations

import os
from pathlib import Path


def mesh_cache_dir() -> Path:
    """$EDEM_CACHE_DIR, else $XDG_CACHE_HOME/edem/meshes, else ~/.cache/edem/meshes."""
    if os.environ.get("EDEM_CACHE_DIR"):
        return Path(os.environ["EDEM_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "edem" / "meshes"
