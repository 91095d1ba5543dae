"""The type stubs match the compiled module, and the package type-checks strictly."""

import subprocess
import sys
import textwrap


def mypy(*args: str, cwd) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", *args], cwd=cwd, capture_output=True, text=True)


def test_stubs_match_the_runtime(tmp_path):
    done = mypy("mypy.stubtest", "sans._sans", cwd=tmp_path)
    assert done.returncode == 0, done.stdout + done.stderr


def test_the_package_and_a_user_script_type_check_strictly(tmp_path):
    script = tmp_path / "use.py"
    script.write_text(
        textwrap.dedent(
            """
            import numpy as np
            import pandas as pd
            import sans

            def mean_rise(path: str) -> float:
                rows: pd.DataFrame = sans.sweep(path, replicas=1)
                return float(rows["rise_time_s"].mean())

            run: sans.Run = sans.run(sans.Scenario.load("scenarios/goto.toml"))
            last: np.ndarray = run.positions[-1]
            f: sans.Field = run.scenario.field
            x, y, v = f.global_max
            try:
                sans.Scenario.load("nope.toml")
            except sans.ConfigError as e:
                where: int | None = e.line
            """
        )
    )
    for target in (["-p", "sans"], [str(script)]):
        done = mypy("mypy", "--strict", *target, cwd=tmp_path)
        assert done.returncode == 0, done.stdout + done.stderr
    bad = tmp_path / "bad.py"
    bad.write_text("import sans\nn: str = sans.Scenario.load('x.toml').count\n")
    done = mypy("mypy", "--strict", str(bad), cwd=tmp_path)
    assert done.returncode != 0 and "incompatible types" in done.stdout.lower()
