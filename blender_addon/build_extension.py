"""Build the Blender extension zip(s): ``make blender-addon``.

    python blender_addon/build_extension.py [--platform linux-x64] [--python 3.11] [--lite]

Stages a copy of the add-on with a manifest that lists the bundled wheels, then
runs Blender's own ``blender_ext.py validate`` and ``build`` (shipped in the bpy
wheel).  Bundled: the pcrecon wheel built from this tree and the *unmodified*
PyPI wheels of its dependency closure, for one platform and Python, without
numpy (Blender ships it) and without Open3D (no wheels for Python 3.13, which
Blender 5.1+ embeds; the features that need it say so in the panel).
``--lite`` bundles only the pcrecon wheel (for tests in an environment that
already has the dependencies).
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tomllib
from importlib import metadata
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ADDON = ROOT / "blender_addon"
EXCLUDE = {"numpy", "open3d", "bpy", "pytest"}
PLATFORMS = {  # Blender platform -> pip platform tags it accepts (Blender 4.2+ needs glibc >= 2.28)
    "linux-x64": ["manylinux2014_x86_64"] + [f"manylinux_2_{m}_x86_64" for m in range(17, 36)] + ["linux_x86_64"],
    "windows-x64": ["win_amd64"],
    "macos-arm64": [f"macosx_{v}_0_arm64" for v in range(11, 16)],
    "macos-x64": ["macosx_10_9_x86_64", "macosx_10_13_x86_64", "macosx_10_15_x86_64"]
                 + [f"macosx_{v}_0_x86_64" for v in range(11, 16)],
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


def closure(platform: str = "linux-x64", python: str = "3.11") -> list[tuple[str, str]]:
    """(name, installed version) of pcrecon's runtime dependency closure for a Blender platform
    and Python, minus EXCLUDE."""
    from packaging.requirements import Requirement

    env = {"extra": "", **MARKERS[platform], "python_version": python,
           "python_full_version": f"{python}.0"}
    seen: dict[str, str] = {}
    todo = [r for r in (metadata.requires("pcrecon") or [])]
    while todo:
        req = Requirement(todo.pop())
        if req.marker is not None and not req.marker.evaluate(env):
            continue
        name = _norm(req.name)
        if name in seen or name in EXCLUDE:
            continue
        try:
            seen[name] = metadata.version(req.name)
        except metadata.PackageNotFoundError:
            continue
        todo += [r for r in (metadata.requires(req.name) or [])]
    return sorted(seen.items())


def build(platform: str, python: str, lite: bool, out: Path) -> Path:
    stage = ROOT / "build" / "blender" / f"{platform}-py{python}" / "pcrecon"
    if stage.exists():
        shutil.rmtree(stage)
    shutil.copytree(ADDON, stage, ignore=shutil.ignore_patterns("__pycache__", "*.zip", "build_extension.py", "wheels"))
    wheels = stage / "wheels"
    wheels.mkdir()
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(wheels), str(ROOT)], check=True)
    if not lite:
        pins = [f"{n}=={v}" for n, v in closure(platform, python)]
        plat = sum((["--platform", t] for t in PLATFORMS[platform]), [])
        subprocess.run([sys.executable, "-m", "pip", "download", "-q", "--no-deps", "--only-binary=:all:",
                        "--python-version", python, "--implementation", "cp", *plat, "-d", str(wheels), *pins],
                       check=True)
    manifest = (ADDON / "blender_manifest.toml").read_text()
    names = sorted(p.name for p in wheels.glob("*.whl"))
    manifest = re.sub(r"^platforms = .*$", f'platforms = ["{platform}"]', manifest, flags=re.M)
    manifest = re.sub(r"^wheels = .*$", "wheels = [\n" + "".join(f'  "./wheels/{n}",\n' for n in names) + "]",
                      manifest, flags=re.M)
    (stage / "blender_manifest.toml").write_text(manifest)
    tomllib.loads(manifest)  # fail here, not in Blender, on a bad manifest
    ext = blender_ext()
    subprocess.run([sys.executable, str(ext), "validate", str(stage)], check=True)
    out.mkdir(parents=True, exist_ok=True)
    suffix = "-lite" if lite else ""
    zpath = out / f"pcrecon-0.1.0-{platform}-py{python}{suffix}.zip"
    subprocess.run([sys.executable, str(ext), "build", "--source-dir", str(stage), "--output-filepath", str(zpath)],
                   check=True, stdout=subprocess.DEVNULL)
    return zpath


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--platform", action="append", choices=sorted(PLATFORMS))
    ap.add_argument("--python", default="3.11")
    ap.add_argument("--lite", action="store_true")
    ap.add_argument("-o", "--output-dir", default=str(ROOT / "dist"))
    args = ap.parse_args(argv)
    for plat in args.platform or ["linux-x64"]:
        print(build(plat, args.python, args.lite, Path(args.output_dir)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
