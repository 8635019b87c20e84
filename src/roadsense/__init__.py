"""roadsense: a reproducible re-run of Sun & Cong (2021), road recognition for MR-damper suspensions."""

from pathlib import Path

__version__ = "0.1.0"


def repo_root() -> Path:
    """The project root: $ROADSENSE_ROOT, else the working directory (stages run from the root)."""
    import os

    return Path(os.environ.get("ROADSENSE_ROOT", os.getcwd())).resolve()


def git_commit() -> str:
    """The checkout's commit, with "-dirty" when tracked files differ from it; "unknown" outside git."""
    import subprocess

    def git(*args):
        return subprocess.run(["git", *args], cwd=repo_root(), capture_output=True, text=True, timeout=10)
    try:
        out, dirty = git("rev-parse", "HEAD"), git("status", "--porcelain", "--untracked-files=no").stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return out.stdout.strip() + ("-dirty" if dirty else "") if out.returncode == 0 else "unknown"
