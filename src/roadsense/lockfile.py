"""requirements.lock against what an environment holds: the check that the install is the lock."""

from importlib import metadata
from pathlib import Path


def _key(name: str) -> str:
    return name.lower().replace("_", "-").replace(".", "-")


def pins(lock: Path) -> dict[str, str]:
    """The lock's `name==version` lines, by normalised name."""
    out = {}
    for n, line in enumerate(Path(lock).read_text().splitlines(), 1):
        line = line.split("#")[0].strip()
        if not line:
            continue
        name, sep, version = line.partition("==")
        if not sep:
            raise ValueError(f"{lock}:{n}: expected 'name==version', got {line!r}")
        out[_key(name)] = version.strip()
    return out


def installed() -> dict[str, str]:
    """This interpreter's distributions, by normalised name."""
    return {_key(d.metadata["Name"]): d.version for d in metadata.distributions()}


def mismatches(lock: Path, have: dict[str, str] | None = None) -> list[str]:
    """One line per pin the environment misses or holds at another version (a local label, +cpu, is the build
    of that version, so it matches)."""
    have = installed() if have is None else {_key(k): v for k, v in have.items()}
    wrong = []
    for name, version in pins(lock).items():
        got = have.get(name, "missing")
        if got.split("+")[0] != version:
            wrong.append(f"{name}: lock {version}, installed {got}")
    return wrong
