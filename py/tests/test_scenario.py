import math
import os
import subprocess
import sys

import pytest

import sans
from conftest import SCENARIOS


def test_every_shipped_scenario_loads_with_its_own_name():
    for name in SCENARIOS:
        s = sans.Scenario.load(f"scenarios/{name}")
        assert s.count >= 1 and s.steps >= 1
        assert s.steps == round(s.duration_s / s.dt_s)


def test_from_dict_repeats_the_file(tmp_path):
    s = sans.Scenario.load("scenarios/max_complex.toml")
    d = s.to_dict()
    again = sans.Scenario.from_dict(d, base_dir="scenarios")
    assert sans.run(again).metrics == sans.run(s).metrics
    d["swarm"]["count"] = 3
    assert sans.Scenario.from_dict(d, base_dir="scenarios").count == 3


def test_replace_checks_as_the_cli_does():
    s = sans.Scenario.load("scenarios/attract.toml")
    assert s.replace(**{"swarm.count": 4, "seed": 11}).count == 4
    assert s.replace(seed=11).seed == 11
    # The checks that tie keys together run again: goto's manual start has 3 positions.
    with pytest.raises(sans.ConfigError, match="expected exactly swarm.count = 4 positions"):
        sans.Scenario.load("scenarios/goto.toml").replace(**{"swarm.count": 4})
    with pytest.raises(sans.ConfigError) as e:
        s.replace(**{"swarm.count": -3})
    assert e.value.key == "swarm.count" and e.value.line is not None
    assert "expected a whole number of at least 1" in str(e.value)
    assert str(e.value).startswith("scenarios/attract.toml:")
    with pytest.raises(sans.ConfigError, match="finite"):
        s.replace(**{"swarm.speed_mps": math.nan})
    with pytest.raises(sans.ConfigError, match="no key `swarm.sped_mps`"):
        s.replace(**{"swarm.sped_mps": 1.0})


def test_errors_carry_the_clis_exact_message(tmp_path, cli):
    bad = tmp_path / "bad.toml"
    field = os.path.abspath("fields/single_source.toml")
    bad.write_text(
        f'name = "x"\nduration_s = 1.0\n[field]\npath = "{field}"\n'
        '[swarm]\ncount = 3\nspeed_mps = 1.0\n[[behavior]]\nkind = "atract"\n'
    )
    # A fresh interpreter: behaviours other tests registered would join the list of kinds.
    probe = (
        "import sans, sys\n"
        "try:\n    sans.Scenario.load(sys.argv[1])\n"
        "except sans.ConfigError as e:\n    print(e.line, e.key)\n    print(e)\n"
    )
    done = subprocess.run([sys.executable, "-c", probe, str(bad)], capture_output=True, text=True, check=True)
    where, message = done.stdout.strip().split("\n", 1)
    assert where == "9 behavior[0].kind"
    assert "did you mean `attract`?" in message
    printed = cli("run", str(bad), "--out", str(tmp_path / "out"), check=False)
    assert printed.returncode != 0
    assert printed.stderr.strip() == f"error: {message}"


def test_malformed_toml_and_wrong_types():
    with pytest.raises(sans.ConfigError) as e:
        sans.Scenario.from_dict({"name": "x", "duration_s": "long"})
    assert e.value.key == "duration_s"
    with pytest.raises(TypeError, match="cannot write a object"):
        sans.Scenario.from_dict({"name": object()})
    with pytest.raises(sans.ConfigError):
        sans.Scenario.load("scenarios/avoid.toml")  # a sweep, not a scenario
