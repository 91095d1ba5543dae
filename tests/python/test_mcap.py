"""run.mcap read with the Python `mcap` reader, decoded with Foxglove's protobuf schemas."""

import csv
import json

import pytest
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from mcap.decoder import DecoderFactory as BaseDecoderFactory
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory


class JsonDecoderFactory(BaseDecoderFactory):
    """Decodes SANS's JSON channels (`/robot/<i>`, `/metrics`)."""

    def decoder_for(self, message_encoding, schema):
        return json.loads if message_encoding == "json" else None


FACTORIES = [DecoderFactory(), JsonDecoderFactory()]


def samples(folder):
    with open(folder / "samples.csv", newline="") as f:
        return [(float(r["t_s"]), int(r["robot"]), float(r["x_m"]), float(r["y_m"]), float(r["value"])) for r in csv.DictReader(f)]


@pytest.mark.parametrize("scenario,every", [("scenarios/contour_complex.toml", 5), ("scenarios/max_complex.toml", 1), ("scenarios/goto.toml", 3)])
def test_robot_positions_equal_the_samples(run, scenario, every):
    folder = run(scenario, "--record", f"every={every}")
    rows = samples(folder)
    n = len({r[1] for r in rows})
    scenes = []
    plots = {}
    with open(folder / "run.mcap", "rb") as f:
        reader = make_reader(f, decoder_factories=FACTORIES)
        summary = reader.get_summary()
        assert summary is not None and summary.chunk_indexes, "indexed and chunked"
        assert all(c.compression == "lz4" for c in summary.chunk_indexes)
        last = -1
        for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=True):
            assert message.log_time >= last
            last = message.log_time
            if channel.topic == "/robots":
                assert decoded.DESCRIPTOR.full_name == "foxglove.SceneUpdate"
                # Decoded again with Foxglove's published schema package: the same message.
                scene = SceneUpdate.FromString(message.data)
                assert scene.SerializeToString() == decoded.SerializeToString()
                scenes.append((message.log_time, scene))
            elif channel.topic.startswith("/robot/"):
                plots.setdefault(int(channel.topic.rsplit("/", 1)[1]), []).append(decoded)
    assert len(scenes) * n == len(rows)
    for k, (log_time, scene) in enumerate(scenes):
        bodies = [e for e in scene.entities if not e.id.endswith("/trail")]
        assert len(bodies) == n
        for i, entity in enumerate(bodies):
            t, robot, x, y, _ = rows[k * n + i]
            assert robot == i and entity.id == f"robot/{i}" and entity.frame_id == "world"
            assert round(t * 1e9) == log_time
            position = entity.spheres[0].pose.position
            assert (position.x, position.y) == (x, y)
    for i, states in plots.items():
        assert [s["value"] for s in states] == [r[4] for r in rows if r[1] == i]


def test_the_field_and_the_contour_are_published_once(run):
    folder = run("scenarios/contour_complex.toml", "--record", "every=50")
    with open(folder / "run.mcap", "rb") as f:
        reader = make_reader(f, decoder_factories=FACTORIES)
        topics = [(c.topic, m.log_time, d) for _, c, m, d in reader.iter_decoded_messages(topics=["/field", "/contour", "/scenario", "/metrics"])]
    names = [t for t, _, _ in topics]
    assert names.count("/field") == 1 and names.count("/contour") == 1 and names.count("/scenario") == 1
    grid = next(d for t, _, d in topics if t == "/field")
    assert grid.column_count >= 100 and grid.fields[0].name == "value"
    assert len(grid.data) == grid.row_stride * grid.column_count  # square: rows == columns
    scenario = next(d for t, _, d in topics if t == "/scenario")
    assert 'name = "contour-complex"' in scenario.message
    metrics = next(d for t, _, d in topics if t == "/metrics")
    assert metrics["percent_time_in_buffer"] > 50


def test_the_swarm_point_cloud_holds_every_robot(run):
    """`/swarm` decodes with Foxglove's published PointCloud schema: one point per robot,
    in robot order, positions the samples' as 32-bit floats."""
    import struct

    from foxglove_schemas_protobuf.PointCloud_pb2 import PointCloud

    folder = run("scenarios/contour_complex.toml", "--record", "every=50")
    rows = samples(folder)
    n = len({r[1] for r in rows})
    with open(folder / "run.mcap", "rb") as f:
        reader = make_reader(f, decoder_factories=FACTORIES)
        clouds = [(m.log_time, PointCloud.FromString(m.data)) for _, _, m, _ in reader.iter_decoded_messages(topics=["/swarm"])]
    assert len(clouds) * n == len(rows)
    for k, (log_time, cloud) in enumerate(clouds):
        assert cloud.frame_id == "world" and cloud.point_stride == 32
        assert [f.name for f in cloud.fields] == ["x", "y", "z", "value", "heading_rad", "bearing_rad", "robot", "working"]
        for i in range(n):
            x, y, z, value = struct.unpack_from("<4f", cloud.data, 32 * i)
            robot, working = struct.unpack_from("<IB", cloud.data, 32 * i + 24)
            t, r, xs, ys, vs = rows[k * n + i]
            assert round(t * 1e9) == log_time and robot == r == i and working == 1 and z == 0.0
            assert (x, y, value) == tuple(struct.unpack("<3f", struct.pack("<3f", xs, ys, vs)))
