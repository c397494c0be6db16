"""Build dist/crowd_cache-<version>.zip with Blender's own extension builder, then validate it.

The manifest sits beside the crowd_cache_addon package, but Blender wants the manifest and an
__init__.py side by side at the zip root. So the build stages exactly what ships (the manifest, a
root __init__.py re-exporting register/unregister, crowd_cache_addon/ and shaders/; with --wheels
also the wheel of meshoptimizer, the levels of detail's simplifier, built for this platform and
listed in the staged manifest's `wheels`) in a temporary folder and runs the builder there;
tests/ and docs/ never reach the zip.

    .venv/bin/python tools/build_extension.py [--output-dir dist] [--wheels]
"""

from __future__ import annotations

import argparse
import base64
import hashlib
import pathlib
import re
import shutil
import subprocess
import sys
import tempfile
import zipfile

ROOT = pathlib.Path(__file__).resolve().parents[1]
SHIPPED_FOLDERS = ("crowd_cache_addon", "shaders")
ROOT_INIT = '''"""Crowd Cache extension root: Blender loads this; the add-on lives in
crowd_cache_addon/."""

from .crowd_cache_addon import register, unregister  # noqa: F401
'''


def manifest_version(manifest: pathlib.Path) -> str:
    match = re.search(r'^version\s*=\s*"([^"]+)"', manifest.read_text(), re.MULTILINE)
    return match.group(1) if match else ""


def package_version() -> str:
    text = (ROOT / "crowd_cache_addon" / "__init__.py").read_text()
    return re.search(r'^__version__\s*=\s*"([^"]+)"', text, re.MULTILINE).group(1)


def pinned(package: str) -> str:
    """The version requirements.txt pins `package` to."""
    text = (ROOT / "requirements.txt").read_text()
    return re.search(rf"^{re.escape(package)}==(\S+)", text, re.MULTILINE).group(1)


def _retag_any_python(wheel: pathlib.Path) -> pathlib.Path:
    """The wheel again, tagged py3-none-<platform>: meshoptimizer's compiled part is a plain
    shared library loaded with ctypes (meshoptimizer/_loader.py), not a CPython extension, so
    it serves any Python 3 of that platform (Blender 4.2 to 4.5 bundle 3.11, Debian's 4.3.2 runs
    3.13). WHEEL's Tag line and its RECORD hash change with it."""
    name, version, _python, _abi, platform = wheel.name[: -len(".whl")].split("-")
    tag = f"py3-none-{platform}"
    target = wheel.with_name(f"{name}-{version}-{tag}.whl")
    with zipfile.ZipFile(wheel) as old, zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as new:
        record_name = next(n for n in old.namelist() if n.endswith(".dist-info/RECORD"))
        wheel_name = record_name.replace("RECORD", "WHEEL")
        text = old.read(wheel_name).decode()
        text = re.sub(r"^Tag: .*$", f"Tag: {tag}", text, flags=re.MULTILINE)
        digest = base64.urlsafe_b64encode(hashlib.sha256(text.encode()).digest()).rstrip(b"=")
        record = [
            f"{wheel_name},sha256={digest.decode()},{len(text.encode())}"
            if line.startswith(wheel_name + ",")
            else line
            for line in old.read(record_name).decode().splitlines()
        ]
        for item in old.infolist():
            if item.filename == wheel_name:
                new.writestr(item.filename, text)
            elif item.filename == record_name:
                new.writestr(item.filename, "\n".join(record) + "\n")
            else:
                new.writestr(item, old.read(item.filename))
    wheel.unlink()
    return target


def build_wheels(folder: pathlib.Path) -> list[str]:
    """The wheels the extension ships with --wheels (Blender's manifest `wheels`):
    meshoptimizer, the levels of detail's simplifier, at its pinned version, for this platform
    (pip wheel; from pip's cache where it is there), for any Python 3. Paths relative to the
    extension's root."""
    wheels = folder / "wheels"
    wheels.mkdir()
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--no-deps",
            "--disable-pip-version-check",
            "-q",
            f"meshoptimizer=={pinned('meshoptimizer')}",
            "-w",
            str(wheels),
        ],
        capture_output=True,
        text=True,
    )
    if done.returncode != 0:
        raise SystemExit(f"pip wheel meshoptimizer failed: {done.stderr.strip()[-300:]}")
    built = [_retag_any_python(path) for path in wheels.glob("*.whl")]
    return sorted(f"./wheels/{path.name}" for path in built)


def stage(folder: pathlib.Path, wheels: bool = False) -> pathlib.Path:
    """Copy what ships into `folder` (the extension's source folder for the builder); with
    `wheels`, the simplifier's wheel too, listed in the staged manifest."""
    manifest = (ROOT / "blender_manifest.toml").read_text()
    if wheels:
        listed = ", ".join(f'"{wheel}"' for wheel in build_wheels(folder))
        # Top-level keys must come before the first [table] of the manifest.
        head, table, rest = manifest.partition("\n[")
        manifest = f"{head}\nwheels = [{listed}]\n{table}{rest}"
    (folder / "blender_manifest.toml").write_text(manifest)
    (folder / "__init__.py").write_text(ROOT_INIT)
    for name in SHIPPED_FOLDERS:
        shutil.copytree(
            ROOT / name, folder / name, ignore=shutil.ignore_patterns("__pycache__", "*.pyc")
        )
    return folder


def blender_extension_cli(argv: list[str]) -> int:
    import bpy  # noqa: F401  (puts Blender's bundled add-ons, bl_pkg among them, on sys.path)

    # isort: split
    import bl_pkg

    return bl_pkg.cli_extension(argv)


def build(output_dir: pathlib.Path, wheels: bool = False) -> pathlib.Path:
    """Build and validate the extension zip (with `wheels`, for this platform only, carrying the
    simplifier); returns its path. Raises SystemExit on failure."""
    version = package_version()
    if manifest_version(ROOT / "blender_manifest.toml") != version:
        raise SystemExit(
            f"blender_manifest.toml: version {manifest_version(ROOT / 'blender_manifest.toml')!r} "
            f"differs from crowd_cache_addon.__version__ {version!r}"
        )
    output_dir = pathlib.Path(output_dir).resolve()
    output_dir.mkdir(parents=True, exist_ok=True)
    zip_path = output_dir / f"crowd_cache-{version}.zip"
    zip_path.unlink(missing_ok=True)
    with tempfile.TemporaryDirectory(prefix="crowd-cache-build-") as staging:
        source = stage(pathlib.Path(staging), wheels)
        if blender_extension_cli(["validate", str(source)]) != 0:
            raise SystemExit("extension validate failed on the staged source")
        if (
            blender_extension_cli(
                ["build", "--source-dir", str(source), "--output-filepath", str(zip_path)]
            )
            != 0
        ):
            raise SystemExit("extension build failed")
    if blender_extension_cli(["validate", str(zip_path)]) != 0:
        raise SystemExit(f"extension validate failed on {zip_path.name}")
    return zip_path


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output-dir", default=str(ROOT / "dist"))
    parser.add_argument(
        "--wheels",
        action="store_true",
        help="ship meshoptimizer's wheel for this platform (levels of detail in Blender); the "
        "zip then installs on this platform only",
    )
    args = parser.parse_args(argv)
    print(build(pathlib.Path(args.output_dir), args.wheels))
    return 0


if __name__ == "__main__":
    sys.exit(main())
