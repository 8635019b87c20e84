"""roadsense: a reproducible re-run of Sun & Cong (2021), road recognition for MR-damper suspensions."""

from pathlib import Path

__version__ = "0.1.0"


def repo_root() -> Path:
    """The project root: $ROADSENSE_ROOT, else the working directory (stages run from the root)."""
    import os

    return Path(os.environ.get("ROADSENSE_ROOT", os.getcwd())).resolve()
