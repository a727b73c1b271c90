"""The package's public API: the names a user imports, the README's Python example, motor numbers 1..6."""

import os
import re
import subprocess
import sys
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_exports_resolve_and_do_not_collide_with_the_cli_modules():
    """Every exported name resolves; run_flight stays the flight function even after the CLI
    module hexfail_mj.fly has been imported (which sets the package attribute 'fly')."""
    import hexfail_mj.fly  # noqa: F401  (the CLI module)
    from hexfail_mj import run_flight
    from hexfail_mj.sim.flight import fly

    assert run_flight is fly
    for name in hexfail_mj.__all__:
        assert getattr(hexfail_mj, name) is not None, name


def test_readme_python_example_runs(tmp_path):
    """The README's "From Python" block, run as a user's script in a clean environment (MUJOCO_GL unset)."""
    block = re.search(r"## From Python\n.*?```python\n(.*?)```", README.read_text(), re.S)
    assert block, "README has no From Python example"
    code = block.group(1)
    assert len(code.strip().splitlines()) <= 12
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM", "DISPLAY")}
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300
    )
    assert out.returncode == 0, out.stderr
    assert "yaw_spinning" in out.stdout and "yaw_sacrificed" in out.stdout
    assert (tmp_path / "fail-1-3-5.mp4").stat().st_size > 10_000
