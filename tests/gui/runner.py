"""Run every tests/gui/check_*.py in its own real Blender window, each on its own virtual screen.

Runs inside the Debian root, as the first process of the run's private namespaces
(tests/gui/run.sh, namespace.sh); its Python is the root's (Blender's own), not the project's.
For each check: a fresh Blender profile (splash off, the extension not installed), a fresh Xvfb
on a free display number (-displayfd), then `blender --python CHECK`. A check passes when Blender
exits 0 and the check wrote out/gui/<check>.json with "passed": true (guitest.run does both).
Blender's output goes to out/gui/<check>.log. A script may ask for another screen size or time
limit on a line of its own: `# gui-screen: 1600x2000`, `# gui-timeout: 600`.
"""

import json
import os
import pathlib
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time

HERE = pathlib.Path(__file__).resolve().parent
CHECKOUT = HERE.parents[1]
OUT = CHECKOUT / "out" / "gui"
ASSETS = CHECKOUT.parent / "shared" / "assets"
SCREEN = "1600x1000"
TIMEOUT_S = 240


def header(script: pathlib.Path, name: str, default: str) -> str:
    match = re.search(rf"^# gui-{name}: (\S+)$", script.read_text(), re.MULTILINE)
    return match.group(1) if match else default


def start_xvfb(screen: str) -> tuple[subprocess.Popen, str]:
    """Xvfb on the first free display number, which it reports itself (-displayfd)."""
    read, write = os.pipe()
    xvfb = subprocess.Popen(
        ["Xvfb", "-displayfd", str(write), "-screen", "0", f"{screen}x24", "-nolisten", "tcp"],
        pass_fds=[write],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    os.close(write)
    with os.fdopen(read) as pipe:
        number = pipe.readline().strip()
    if not number:
        xvfb.kill()
        raise SystemExit("make test-gui: Xvfb did not start (no display number reported)")
    return xvfb, f":{number}"


def stop(process: subprocess.Popen):
    if process.poll() is None:
        process.terminate()
        try:
            process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


def base_profile(folder: pathlib.Path, env: dict):
    """Preferences saved once without the splash screen, which would cover the window."""
    expr = (
        "import bpy; bpy.context.preferences.view.show_splash = False; bpy.ops.wm.save_userpref()"
    )
    subprocess.run(
        ["blender", "-b", "--factory-startup", "--python-expr", expr],
        env=dict(env, BLENDER_USER_RESOURCES=str(folder)),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        check=True,
        timeout=120,
    )


def run_check(script: pathlib.Path, work: pathlib.Path, env: dict) -> tuple[bool, str, float]:
    name = script.stem
    profile = work / "profiles" / name
    shutil.copytree(work / "profiles" / "base", profile)
    temporary = work / "tmp" / name  # Blender's temporary folder: its crash report lands here
    temporary.mkdir(parents=True)
    result_path = OUT / f"{name}.json"
    width, height = header(script, "screen", SCREEN).split("x")
    timeout = float(header(script, "timeout", str(TIMEOUT_S)))
    xvfb, display = start_xvfb(f"{width}x{height}")
    start = time.perf_counter()
    try:
        with open(OUT / f"{name}.log", "w") as log:
            blender = subprocess.Popen(
                ["blender", "-p", "0", "0", width, height, "--python", str(script)],
                env=dict(
                    env,
                    DISPLAY=display,
                    BLENDER_USER_RESOURCES=str(profile),
                    TMPDIR=str(temporary),
                    CROWD_CACHE_GUI_RESULT=str(result_path),
                ),
                cwd=work,
                stdout=log,
                stderr=subprocess.STDOUT,
            )
            try:
                code = blender.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                stop(blender)
                return False, f"timed out after {timeout:.0f} s", time.perf_counter() - start
    finally:
        stop(xvfb)
    seconds = time.perf_counter() - start
    for crash in temporary.glob("*.crash.txt"):
        shutil.copy(crash, OUT / f"{name}.crash.txt")
    try:
        result = json.loads(result_path.read_text())
    except (OSError, ValueError):
        result = {}
    if result.get("passed") is True and code == 0:
        if "Traceback" in (OUT / f"{name}.log").read_text(errors="replace"):
            return False, "a Traceback in its log (an exception inside Blender)", seconds
        return True, "", seconds
    why = result.get("error") or "the check wrote no result (see its log)"
    return False, f"{why} (Blender exit status {code})", seconds


def main() -> int:
    # SIGTERM ends the run like Ctrl-C; whatever is left is ended with the namespace.
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    if not ASSETS.is_dir():
        print(f"make test-gui: the shared characters are absent ({ASSETS}), the checks need them")
        return 1
    wanted = {n.strip() for n in os.environ.get("GUI_CHECKS", "").split(",") if n.strip()}
    scripts = [
        s
        for s in sorted(HERE.glob("check_*.py"))
        if not wanted or s.stem in wanted or s.stem.removeprefix("check_") in wanted
    ]
    if not scripts:
        print(f"make test-gui: no check matches GUI_CHECKS={os.environ.get('GUI_CHECKS')}")
        return 1
    zips = sorted((OUT / "dist").glob("crowd_cache-*.zip"))
    work = pathlib.Path(tempfile.mkdtemp(prefix="crowd-cache-gui-"))
    env = dict(
        os.environ,
        HOME=str(work),
        MESA_SHADER_CACHE_DIR=str(work / "mesa"),  # shared by this run's checks only
        CROWD_CACHE_GUI_OUT=str(OUT),
        CROWD_CACHE_ZIP=str(zips[-1]),
        CROWD_CACHE_ASSETS=str(ASSETS),
    )
    version = subprocess.run(["blender", "--version"], capture_output=True, text=True).stdout
    print(f"tests/gui: {version.splitlines()[0]}, {len(scripts)} checks", flush=True)
    base_profile(work / "profiles" / "base", env)
    failures = 0
    try:
        for script in scripts:
            ok, why, seconds = run_check(script, work, env)
            failures += not ok
            line = f"{'ok  ' if ok else 'FAIL'} tests/gui/{script.name} ({seconds:.0f} s)"
            print(line + ("" if ok else f": {why}"), flush=True)
    except KeyboardInterrupt:
        print("tests/gui: interrupted", flush=True)
        return 130
    passed = len(scripts) - failures
    print(f"tests/gui: {passed} passed, {failures} failed; screenshots in out/gui/")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
