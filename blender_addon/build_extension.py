"""Build the Blender extension zip(s): ``make blender-addon``.

    python blender_addon/build_extension.py [--platform linux-x64] [--python 3.11] [--lite]

Stages a copy of the add-on with a manifest that lists the bundled wheels, then
runs Blender's own ``blender_ext.py validate`` and ``build`` (shipped in the bpy
wheel).  Bundled: the pcrecon wheel built from this tree and the *unmodified*
PyPI wheels of what the panel's tools import, for one platform and one Python:

- pcrecon's runtime requirements, read from this tree's ``pyproject.toml`` (not from the
  metadata of an installed pcrecon, which may be older), with the extras the panel's tools
  need (:data:`EXTRAS`: the deviation tool's numba), and their requirements with the extras
  asked for (laspy's ``lazrs`` backend: LAZ read and write),
- minus what Blender ships (:data:`BLENDER_SHIPS`) and what no panel tool imports
  (:data:`NOT_USED`),
- Open3D (deviation's registration) as the package that has wheels for the target
  (:data:`OPEN3D`: the CPU-only build on Linux, 105 MB instead of the 400 MB CUDA
  build), with only the packages ``import open3d`` itself needs (:data:`OPEN3D_IMPORTS`;
  its declared web-visualizer/Jupyter requirements are never used by the add-on).

A dependency without a wheel for the target is left out and listed in the zip's
``bundle.json``; the panel disables the tools that need it and says why (poll).
The manifest's Blender version range follows the Python the wheels are for
(:data:`BLENDER_FOR_PYTHON`), so a 3.13 zip cannot install into a 3.11 Blender and back.

``--lite`` bundles only the pcrecon wheel (for an environment that has the dependencies).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import re
import shutil
import subprocess
import sys
import tomllib
from importlib import metadata
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ADDON = ROOT / "blender_addon"
VERSION = "0.1.0"

#: Blender's own Python packages (its bundled site-packages): never bundle a second copy
BLENDER_SHIPS = {"numpy", "requests", "certifi", "charset-normalizer", "idna", "urllib3", "zstandard",
                 "cython", "bpy"}
#: pcrecon's extras the panel's tools need: deviation runs registration (Open3D) and M3C2 (numba).
#: Not [cluster], [train] or [test] (see NOT_USED)
EXTRAS = ("deviation",)
#: requirements no panel tool imports, with the reason (none of them is a base requirement or in
#: EXTRAS: a guard, and the zip's bundle.json lists them)
NOT_USED = {
    "trimesh": "used by the tests only",
    "scikit-learn": "training the scaffold classifier (the shipped forest is plain numpy) and an optional DBSCAN backend",
    "dask": "facades on a cluster; the panel runs facades serially",
    "pytest": "tests",
}
#: the Open3D distribution per Blender platform (None: no wheels of the pinned version)
OPEN3D = {"linux-x64": "open3d-cpu", "windows-x64": "open3d", "macos-arm64": "open3d", "macos-x64": None}
#: what ``import open3d`` imports (open3d/visualization/draw_plotly.py imports plotly and dash
#: at module level); flask, nbformat, ipywidgets, configargparse are only for its web
#: visualizer / Jupyter widgets.  Checked by the isolated Blender test (tests/test_blender_addon.py).
OPEN3D_IMPORTS = ["dash", "plotly", "narwhals", "packaging", "pydantic", "pydantic-core", "annotated-types",
                  "typing-inspection", "typing-extensions", "janus", "werkzeug", "markupsafe"]
#: Blender versions that embed each Python (blender_version_max is exclusive)
BLENDER_FOR_PYTHON = {"3.11": ("4.2.0", "5.1.0"), "3.13": ("5.1.0", None)}
#: size budget of one zip and of one installed extension (see BENCHMARKS.md, "Blender extension")
BUDGET_ZIP_MB = 420
BUDGET_INSTALLED_MB = 1800

PLATFORMS = {  # Blender platform -> pip platform tags it accepts (Blender 4.2+ needs glibc >= 2.28)
    "linux-x64": ["manylinux2014_x86_64"] + [f"manylinux_2_{m}_x86_64" for m in range(17, 36)] + ["linux_x86_64"],
    "windows-x64": ["win_amd64"],
    "macos-arm64": [f"macosx_{v}_0_arm64" for v in range(11, 16)],
    "macos-x64": ["macosx_10_9_x86_64", "macosx_10_13_x86_64", "macosx_10_15_x86_64"]
                 + [f"macosx_{v}_0_x86_64" for v in range(11, 16)],
}
#: environment markers of each Blender platform (the dependencies' markers are evaluated for
#: the platform the extension is built for, not for the machine that builds it)
MARKERS = {
    "linux-x64": {"sys_platform": "linux", "platform_system": "Linux", "os_name": "posix",
                  "platform_machine": "x86_64"},
    "windows-x64": {"sys_platform": "win32", "platform_system": "Windows", "os_name": "nt",
                    "platform_machine": "AMD64"},
    "macos-arm64": {"sys_platform": "darwin", "platform_system": "Darwin", "os_name": "posix",
                    "platform_machine": "arm64"},
    "macos-x64": {"sys_platform": "darwin", "platform_system": "Darwin", "os_name": "posix",
                  "platform_machine": "x86_64"},
}


def blender_ext() -> Path:
    import importlib.util

    spec = importlib.util.find_spec("bpy")
    if spec is None or spec.origin is None:
        raise SystemExit("bpy is not installed: pip install bpy==5.0.1 (needed for blender_ext.py)")
    hits = sorted(Path(spec.origin).parent.glob("*/scripts/addons_core/bl_pkg/cli/blender_ext.py"))
    if not hits:
        raise SystemExit("blender_ext.py not found in the bpy wheel")
    return hits[-1]


def _norm(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def _applying(requirements: list[str], env: dict, extras=()) -> list[tuple[str, tuple[str, ...]]]:
    """(name, extras asked for) of the requirements that apply to ``env`` with ``extras``."""
    from packaging.requirements import Requirement

    out = []
    for r in requirements:
        req = Requirement(r)
        if req.marker is None or any(req.marker.evaluate({**env, "extra": e}) for e in ("", *extras)):
            out.append((req.name, tuple(sorted(req.extras))))
    return out


def _pcrecon_requirements(env: dict) -> list[tuple[str, tuple[str, ...]]]:
    """pcrecon's base requirements and those of :data:`EXTRAS`, from this tree's pyproject.toml."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    reqs = list(project["dependencies"])
    for extra in EXTRAS:
        reqs += project["optional-dependencies"][extra]
    return _applying(reqs, env)


def closure(platform: str = "linux-x64", python: str = "3.11") -> list[tuple[str, str]]:
    """(name, installed version) of the wheels to bundle for a Blender platform and Python.

    pcrecon's requirements with EXTRAS (with laspy's ``lazrs`` extra) and theirs, minus
    BLENDER_SHIPS and NOT_USED; Open3D is replaced by OPEN3D[platform] with OPEN3D_IMPORTS.
    """
    env = {"extra": "", **MARKERS[platform], "python_version": python, "python_full_version": f"{python}.0"}
    skip = BLENDER_SHIPS | set(NOT_USED)
    seen: dict[str, str] = {}
    todo = _pcrecon_requirements(env)
    done: set[tuple[str, tuple[str, ...]]] = set()
    while todo:
        name, extras = todo.pop()
        name = _norm(name)
        if (name, extras) in done or name in skip:
            continue
        done.add((name, extras))
        if name == "open3d":
            o3d = OPEN3D[platform]
            if o3d is not None:
                seen[o3d] = metadata.version("open3d")  # open3d-cpu is released with the same versions
                # the verified import closure, not dash's declared requirements (flask, ...)
                seen.update((n, metadata.version(n)) for n in OPEN3D_IMPORTS if n not in skip)
            continue
        try:
            seen[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            continue
        todo += _applying(metadata.requires(name) or [], env, extras)
    return sorted(seen.items())


def _download(pins: list[str], platform: str, python: str, cache: Path) -> dict[str, str]:
    """Download each pinned wheel into ``cache`` (kept between builds); returns {name: reason}
    for those without a wheel for the target."""
    plat = sum((["--platform", t] for t in PLATFORMS[platform]), [])
    base = [sys.executable, "-m", "pip", "download", "-q", "--no-deps", "--only-binary=:all:",
            "--python-version", python, "--implementation", "cp", *plat, "-d", str(cache)]
    r = subprocess.run(base + pins, capture_output=True, text=True)
    if r.returncode == 0:
        return {}
    missing = {}
    for pin in pins:  # one at a time, to learn which have no wheel
        if subprocess.run(base + [pin], capture_output=True, text=True).returncode != 0:
            missing[pin.split("==")[0]] = f"no wheel of {pin} for {platform} / Python {python} on PyPI"
    return missing


def _wheel_for(cache: Path, name: str, version: str) -> Path | None:
    for w in sorted(cache.glob("*.whl")):
        dist, ver = w.name.split("-")[:2]
        if _norm(dist) == name and ver == version:
            return w
    return None


def manifest_text(platform: str, python: str, wheel_names: list[str]) -> str:
    """The staged manifest: one platform, the Blender range of ``python``, the bundled wheels."""
    lo, hi = BLENDER_FOR_PYTHON[python]
    text = (ADDON / "blender_manifest.toml").read_text()
    text = re.sub(r"^platforms = .*$", f'platforms = ["{platform}"]', text, flags=re.M)
    text = re.sub(r'^blender_version_min = .*$', f'blender_version_min = "{lo}"'
                  + (f'\nblender_version_max = "{hi}"' if hi else ""), text, flags=re.M)
    text = re.sub(r"^wheels = .*$", "wheels = [\n" + "".join(f'  "./wheels/{n}",\n' for n in wheel_names) + "]",
                  text, flags=re.M)
    tomllib.loads(text)  # fail here, not in Blender, on a bad manifest
    return text


def zip_name(platform: str, python: str, lite: bool = False) -> str:
    return f"pcrecon-{VERSION}-{platform}-py{python.replace('.', '')}{'-lite' if lite else ''}.zip"


def build(platform: str, python: str, lite: bool, out: Path) -> Path:
    stage = ROOT / "build" / "blender" / f"{platform}-py{python}" / "pcrecon"
    if stage.exists():
        shutil.rmtree(stage)
    shutil.copytree(ADDON, stage, ignore=shutil.ignore_patterns("__pycache__", "*.zip", "build_extension.py", "wheels"))
    wheels = stage / "wheels"
    wheels.mkdir()
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q",
                    "-w", str(wheels), str(ROOT)], check=True)
    bundle = {"platform": platform, "python": python, "wheels": [], "missing": {}, "not_bundled": {
        **{n: "Blender ships it" for n in sorted(BLENDER_SHIPS)}, **NOT_USED}}
    if not lite:
        cache = ROOT / "build" / "wheel-cache" / f"{platform}-py{python}"
        cache.mkdir(parents=True, exist_ok=True)
        pins = closure(platform, python)
        bundle["missing"] = _download([f"{n}=={v}" for n, v in pins], platform, python, cache)
        if platform == "macos-x64" or OPEN3D[platform] is None:
            bundle["missing"]["open3d"] = f"no Open3D wheel for {platform}"
        for n, v in pins:
            if n not in bundle["missing"]:
                shutil.copy2(_wheel_for(cache, n, v), wheels)
    names = sorted(p.name for p in wheels.glob("*.whl"))
    bundle["wheels"] = names
    (stage / "bundle.json").write_text(json.dumps(bundle, indent=1, sort_keys=True) + "\n")
    (stage / "blender_manifest.toml").write_text(manifest_text(platform, python, names))
    ext = blender_ext()
    subprocess.run([sys.executable, str(ext), "validate", str(stage)], check=True)
    out.mkdir(parents=True, exist_ok=True)
    zpath = out / zip_name(platform, python, lite)
    subprocess.run([sys.executable, str(ext), "build", "--source-dir", str(stage), "--output-filepath", str(zpath)],
                   check=True, capture_output=True)
    size = zpath.stat().st_size / 1e6
    if not lite and size > BUDGET_ZIP_MB:
        raise SystemExit(f"{zpath.name}: {size:.0f} MB, over the {BUDGET_ZIP_MB} MB budget (BENCHMARKS.md)")
    return zpath


def source_key(platform: str, python: str, lite: bool) -> str:
    """Hash of everything that goes into a zip (add-on, pcrecon sources, pins): the tests cache
    the built zip under build/ by this key."""
    h = hashlib.sha256(f"{platform} {python} {lite}".encode())
    files = sorted(p for d in ("blender_addon", "pcrecon") for p in (ROOT / d).rglob("*")
                   if p.is_file() and "__pycache__" not in p.parts and p.suffix != ".zip")
    for p in files + [ROOT / "pyproject.toml"]:
        h.update(str(p.relative_to(ROOT)).encode())
        h.update(p.read_bytes())
    if not lite:
        h.update(repr(closure(platform, python)).encode())
    return h.hexdigest()[:16]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--platform", action="append", choices=sorted(PLATFORMS))
    ap.add_argument("--python", default="3.11", choices=sorted(BLENDER_FOR_PYTHON))
    ap.add_argument("--lite", action="store_true")
    ap.add_argument("-o", "--output-dir", default=str(ROOT / "dist"))
    args = ap.parse_args(argv)
    for plat in args.platform or ["linux-x64"]:
        print(build(plat, args.python, args.lite, Path(args.output_dir)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
