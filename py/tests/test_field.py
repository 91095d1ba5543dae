import numpy as np
import pytest

import sans


@pytest.fixture(scope="module")
def complex_field():
    return sans.Field.load("fields/complex.toml")


def test_values_on_arrays_of_any_shape_match_point_by_point(complex_field):
    rng = np.random.default_rng(7)
    x = rng.uniform(-300, 300, size=(4, 5, 3))
    y = rng.uniform(-300, 300, size=(4, 5, 3))
    v = complex_field.value(x, y)
    assert v.shape == (4, 5, 3) and v.dtype == np.float64
    for idx in [(0, 0, 0), (3, 4, 2), (1, 2, 1)]:
        assert v[idx] == complex_field.value(float(x[idx]), float(y[idx]))
    # Broadcasting: a row of x against a column of y.
    grid = complex_field.value(np.linspace(-10, 10, 7)[None, :], np.linspace(0, 5, 3)[:, None])
    assert grid.shape == (3, 7)
    assert isinstance(complex_field.value(1.0, 2.0), float)


def test_shapes_that_do_not_broadcast_are_refused_and_a_ctrl_c_is_not_swallowed(complex_field, monkeypatch):
    with pytest.raises(ValueError, match="x and y do not broadcast to one shape"):
        complex_field.value(np.zeros(3), np.zeros(2))

    # A Ctrl-C that lands while numpy broadcasts stays a KeyboardInterrupt (the testbed
    # emulator's loop ends on one; it was once turned into the ValueError above).
    def interrupted(*arrays):
        raise KeyboardInterrupt

    monkeypatch.setattr(np, "broadcast_arrays", interrupted)
    with pytest.raises(KeyboardInterrupt):
        complex_field.value(np.zeros(3), np.zeros(3))


def test_large_arrays_are_sampled_in_parallel_to_the_same_bits(complex_field):
    x = np.linspace(-300, 300, 100_003)
    y = np.cos(x)
    v = complex_field.value(x, y)
    again = np.array([complex_field.value(a, b) for a, b in zip(x[::9973], y[::9973])])
    assert np.array_equal(v[::9973], again)


def test_gradient_matches_finite_differences(complex_field):
    x, y = np.array([10.0, -120.0, 200.0]), np.array([5.0, 40.0, -150.0])
    gx, gy = complex_field.gradient(x, y)
    h = 1e-4
    fx = (complex_field.value(x + h, y) - complex_field.value(x - h, y)) / (2 * h)
    fy = (complex_field.value(x, y + h) - complex_field.value(x, y - h)) / (2 * h)
    assert np.allclose(gx, fx, rtol=1e-5, atol=1e-6) and np.allclose(gy, fy, rtol=1e-5, atol=1e-6)


def test_extrema_are_those_sans_field_info_lists(complex_field, cli):
    ext = complex_field.extrema()
    kinds = {e["kind"] for e in ext}
    assert {"maximum", "minimum", "saddle"} <= kinds
    top = max((e for e in ext if e["kind"] == "maximum"), key=lambda e: e["value"])
    x, y, v = complex_field.global_max
    assert (top["x"], top["y"], top["value"]) == pytest.approx((x, y, v), abs=1e-6)
    info = cli("field", "info", "fields/complex.toml").stdout
    assert f"{v:.4f}" in info


def test_contours_lie_on_their_level(complex_field):
    pieces = complex_field.contour(30.0)
    assert pieces and all(p.ndim == 2 and p.shape[1] == 2 for p in pieces)
    for p in pieces:
        vals = complex_field.value(p[:, 0], p[:, 1])
        assert np.max(np.abs(vals - 30.0)) < 0.05
    with pytest.raises(ValueError, match="finite"):
        complex_field.contour(float("nan"))


def test_grid_spans_the_domain(complex_field):
    X, Y, Z = complex_field.grid(11, 7)
    assert X.shape == Y.shape == Z.shape == (7, 11)
    xmin, xmax, ymin, ymax = complex_field.domain
    assert (X.min(), X.max(), Y.min(), Y.max()) == (xmin, xmax, ymin, ymax)
    assert Z[3, 5] == complex_field.value(X[3, 5], Y[3, 5])


def test_missing_and_corrupt_fields_raise_field_errors(tmp_path):
    with pytest.raises(sans.FieldError) as e:
        sans.Field.load(tmp_path / "nope.toml")
    assert "nope.toml" in str(e.value)
    (tmp_path / "bad.csv").write_text("1,2,3\n4,five,6\n")
    (tmp_path / "grid.toml").write_text(
        'name = "g"\ndomain = [0.0, 10.0, 0.0, 10.0]\n[grid]\npath = "bad.csv"\n'
    )
    with pytest.raises(sans.FieldError) as e:
        sans.Field.load(tmp_path / "grid.toml")
    assert "bad.csv" in str(e.value)
    assert isinstance(e.value, sans.ConfigError) and isinstance(e.value, sans.SansError)


def test_a_field_that_changes_in_time_is_read_at_the_time_given(complex_field):
    drifting = sans.Field.load("fields/drifting_source.toml")
    assert drifting.changes_in_time and not complex_field.changes_in_time
    # The top where the velocity has carried it (docs/fields-in-time.md).
    for t in [0.0, 12.5, 30.0]:
        x, y = 215.0 + t * -1.6, 150.0 + t * -1.2
        assert drifting.value(x, y, t=t) == 50.0
        gx, gy = drifting.gradient(x, y, t=t)
        assert abs(gx) < 1e-12 and abs(gy) < 1e-12
    assert drifting.value(215.0, 150.0, t=30.0) < 50.0
    # A field that does not change is the same at every time.
    xs = np.linspace(-300.0, 300.0, 7)
    assert np.array_equal(complex_field.value(xs, xs, t=99.0), complex_field.value(xs, xs))
    with pytest.raises(ValueError, match="finite time"):
        drifting.value(0.0, 0.0, t=float("nan"))
