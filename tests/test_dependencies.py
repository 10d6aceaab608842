"""Every pinned dependency is imported by the package for its purpose, and every third-party import is pinned."""

import ast
import re
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("inferact", "baselines", "ablations")

# Distribution name -> the module it is imported as (where the two differ).
IMPORT_NAME = {
    "opencv-python-headless": "cv2",
    "scikit-learn": "sklearn",
    "rerun-sdk": "rerun",
    "tensorboardx": "tensorboardX",
    "imageio-ffmpeg": "imageio_ffmpeg",
    "mujoco-mjx": "mujoco.mjx",
    "pyyaml": "yaml",
}
# Pinned without being imported by name: jax loads jaxlib itself (and needs the matching version).
NEEDED_BY_ANOTHER = {"jaxlib": "jax"}


def _pins() -> dict[str, str]:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    pins = {}
    for spec in project["dependencies"]:
        m = re.fullmatch(r"([A-Za-z0-9_.\-]+)==([0-9][A-Za-z0-9.\-]*)", spec)
        assert m, f"{spec!r} is not an exact pin (name==version)"
        pins[m.group(1).lower()] = m.group(2)
    return pins


def _extra_pins() -> dict[str, str]:
    """Pins of the optional extras (``pip install -e '.[ray]'``): importable where the package imports them lazily."""
    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"].get("optional-dependencies", {})
    pins = {}
    for spec in (s for specs in extras.values() for s in specs):
        m = re.fullmatch(r"([A-Za-z0-9_.\-]+)(?:\[[A-Za-z0-9_,\-]+\])?==([0-9][A-Za-z0-9.\-]*)", spec)
        assert m, f"optional {spec!r} is not an exact pin (name==version)"
        pins[m.group(1).lower()] = m.group(2)
    return pins


def _imports() -> set[str]:
    """Dotted module names imported anywhere in the package (``from a import b`` counts as a and a.b)."""
    found = set()
    for package in PACKAGES:
        for path in (ROOT / package).rglob("*.py"):
            for node in ast.walk(ast.parse(path.read_text(), str(path))):
                if isinstance(node, ast.Import):
                    found.update(alias.name for alias in node.names)
                elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                    found.add(node.module)
                    found.update(f"{node.module}.{alias.name}" for alias in node.names)
    return found


def _imported(module: str, imports: set[str]) -> bool:
    return any(name == module or name.startswith(module + ".") for name in imports)


def test_every_pinned_package_is_imported():
    imports = _imports()
    unused = []
    for dist in _pins():
        if dist in NEEDED_BY_ANOTHER:
            assert NEEDED_BY_ANOTHER[dist] in _pins(), f"{dist} is pinned for {NEEDED_BY_ANOTHER[dist]}, which is not"
            continue
        if not _imported(IMPORT_NAME.get(dist, dist.replace("-", "_")), imports):
            unused.append(dist)
    assert not unused, f"pinned but imported by no module of {PACKAGES}: {unused}"


def test_every_third_party_import_is_pinned():
    provided = {IMPORT_NAME.get(d, d.replace("-", "_")).split(".")[0] for d in {**_pins(), **_extra_pins()}}
    local = set(PACKAGES)
    top = {name.split(".")[0] for name in _imports()}
    missing = sorted(top - provided - local - set(sys.stdlib_module_names) - {"__future__"})
    assert not missing, f"imported but not pinned in pyproject.toml: {missing}"
