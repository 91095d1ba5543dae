import subprocess
import sys

from conftest import ROOT


def test_the_thesis_figure_example_draws_its_picture(tmp_path):
    out = tmp_path / "figure.png"
    done = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "avoid_range_figure.py"), "--out", str(out)],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 50_000


def test_the_swarm_against_cluster_example_prints_its_table():
    done = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "swarm_vs_cluster.py"), "--quick"],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr
    rows = [line for line in done.stdout.splitlines() if line.startswith("| ") and "---" not in line]
    # The header, then 2 tasks x 2 controllers x 3 failure cases.
    assert len(rows) == 1 + 12, done.stdout
    cluster_max = [r for r in rows if r.startswith("| maximum | cluster")]
    assert "| none | 2 of 2 |" in cluster_max[0], cluster_max
    assert "| robot 1 silent at 5 s | 0 of 2 |" in cluster_max[1], cluster_max


def test_the_thesis_figure_example_leaves_the_tracked_picture_alone(tmp_path):
    # With no arguments it wrote docs/images/figure45_46.png, a tracked file.
    tracked = ROOT / "docs" / "images" / "figure45_46.png"
    before = tracked.read_bytes()
    done = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "avoid_range_figure.py")], capture_output=True, text=True, cwd=tmp_path
    )
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "out" / "figure45_46.png").stat().st_size > 50_000
    assert tracked.read_bytes() == before


def test_the_docs_stand_alone():
    # What a user reads never sends them outside the repository.
    for doc in [ROOT / "README.md", ROOT / "py" / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        text = doc.read_text()
        assert "../shared" not in text and "shared/spec" not in text, doc
    for ref in ["docs/files.md", "docs/model.md"]:
        assert (ROOT / ref).is_file() and f"({ref})" in (ROOT / "README.md").read_text(), ref
