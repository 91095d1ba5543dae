import numpy as np
import pytest

import sans


class PyAttract:
    """Thesis Eq. 5-8 in Python: the sum of the unit vectors toward the neighbours,
    added in the same order as SANS's built-in `attract`, so the sums are bit-identical."""

    def vector(self, i, view):
        vx = vy = 0.0
        for ux, uy in view.neighbor_units:
            vx += ux
            vy += uy
        return (vx, vy)


class Drift:
    def __init__(self, dx=1.0, dy=0.0):
        self.d = (dx, dy)

    def vector(self, i, view):
        return self.d


class Broken:
    def vector(self, i, view):
        return 1 / 0


class WrongShape:
    def vector(self, i, view):
        return (1.0, 2.0, 3.0)


@pytest.fixture(autouse=True, scope="module")
def registered():
    sans.register_behavior("py_attract", PyAttract)
    sans.register_behavior("drift", Drift)
    sans.register_behavior("broken", Broken)
    sans.register_behavior("wrong_shape", WrongShape)


def with_kind(path, index, kind, **keys):
    d = sans.Scenario.load(path).to_dict()
    d["behavior"][index] = {**{k: v for k, v in d["behavior"][index].items() if k in ("gain", "normalize")},
                            "kind": kind, **keys}
    return sans.Scenario.from_dict(d, base_dir="scenarios")


def attract_index(path):
    return sans.Scenario.load(path).behaviors.index("attract")


@pytest.mark.parametrize("path", ["scenarios/max_complex.toml", "scenarios/flock.toml"])
def test_a_python_law_stacks_with_the_built_in_ones_bit_for_bit(path):
    i = attract_index(path)
    builtin = sans.run(path)
    python = sans.run(with_kind(path, i, "py_attract"))
    assert python.scenario.behaviors[i] == "py_attract"
    assert np.array_equal(python.positions, builtin.positions)
    assert python.metrics == builtin.metrics


def test_gain_and_normalize_apply_as_for_any_behaviour():
    path = "scenarios/max_complex.toml"
    i = attract_index(path)
    base = sans.Scenario.load(path)
    for keys in ({"gain": 3.0}, {"normalize": True}, {"gain": 0.5, "normalize": True}):
        over = {f"behavior[{i}].{k}": v for k, v in keys.items()}
        builtin = sans.run(base.replace(**over))
        python = sans.run(with_kind(path, i, "py_attract").replace(**over))
        assert np.array_equal(python.positions, builtin.positions), keys


def test_the_view_holds_what_the_robot_knows():
    seen = []

    class Spy:
        def vector(self, i, view):
            seen.append(view)
            return (0.0, 0.0)

    sans.register_behavior("spy", Spy)
    s = with_kind("scenarios/max_complex.toml", 1, "spy").replace(duration_s=0.01)
    run = sans.run(s)
    v = seen[0]
    assert (v.index, v.robots, v.time_s) == (0, 5, 0.0)
    assert np.array_equal(v.position, run.positions[0, 0])
    assert v.reading == run.values[0, 0]
    assert list(v.neighbors) == sorted(v.neighbors) and 0 not in v.neighbors
    assert v.neighbor_positions.shape == (len(v.neighbors), 2)
    d = v.neighbor_positions - v.position
    assert np.allclose(np.hypot(d[:, 0], d[:, 1]), v.neighbor_distances)
    assert np.allclose(v.neighbor_units * v.neighbor_distances[:, None], d)
    assert np.array_equal(v.neighbor_readings, run.values[0, v.neighbors])


def test_keys_become_constructor_arguments():
    s = with_kind("scenarios/goto.toml", 0, "drift", dx=0.0, dy=2.0)
    run = sans.run(s)
    assert np.all(np.diff(run.positions[:, 0, 1]) > 0)
    with pytest.raises(sans.ConfigError, match="could not be built") as e:
        with_kind("scenarios/goto.toml", 0, "drift", speed=2.0)
    assert e.value.key == "behavior[0].kind"


def test_failures_raise_behavior_errors_with_the_cause():
    with pytest.raises(sans.BehaviorError, match="`broken` failed at robot 0") as e:
        sans.run(with_kind("scenarios/goto.toml", 0, "broken"))
    assert isinstance(e.value.__cause__, ZeroDivisionError)
    with pytest.raises(sans.BehaviorError, match="expected two finite numbers"):
        sans.run(with_kind("scenarios/goto.toml", 0, "wrong_shape"))


def test_registration_is_checked():
    with pytest.raises(ValueError, match="built-in"):
        sans.register_behavior("attract", PyAttract)
    with pytest.raises(TypeError):
        sans.register_behavior("thing", 3)
    assert "py_attract" in sans.behavior_kinds()
    with pytest.raises(sans.ConfigError, match="did you mean `py_attract`"):
        with_kind("scenarios/goto.toml", 0, "py_atract")


def test_large_swarms_call_python_from_the_parallel_stepper():
    d = sans.Scenario.load("scenarios/flock.toml").to_dict()
    d["swarm"]["count"] = 700
    d["duration_s"] = 0.05
    builtin = sans.run(sans.Scenario.from_dict(d, base_dir="scenarios"))
    i = d_index = [b["kind"] for b in d["behavior"]].index("attract")
    d["behavior"][d_index]["kind"] = "py_attract"
    python = sans.run(sans.Scenario.from_dict(d, base_dir="scenarios"))
    assert python.scenario.behaviors[i] == "py_attract"
    assert np.array_equal(python.positions, builtin.positions)
