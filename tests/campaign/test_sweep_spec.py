"""The sweep spec: the grid it describes, and bad specs as one clear error naming the key."""

import pytest

from softservo.cli import main
from softservo.cli.campaign.spec import read_spec
from softservo.toml_check import SceneError


def write(tmp_path, text):
    path = tmp_path / "spec.toml"
    path.write_text(text)
    return path


def test_grid_is_the_product_of_the_axes(tmp_path):
    spec = read_spec(
        write(
            tmp_path,
            'scene = "diamond"\nsteps = 40\n[axes]\nkp = [0.3, 0.5, 1.0]\n'
            "latency = {start = 0, stop = 2, step = 1}\nattach_offset = [[0, 0, 0], [1, 0, 0]]\n",
        )
    )
    points = spec.points()
    assert spec.size == len(points) == 3 * 3 * 2
    assert {p.options["latency"] for p in points} == {0, 1, 2}
    assert {p.options["attach_offset"] for p in points} == {(0.0, 0.0, 0.0), (1.0, 0.0, 0.0)}
    assert all(p.options["steps"] == 40 for p in points)
    assert len({p.point_id for p in points}) == len(points)
    # the same options give the same id (what --resume relies on)
    assert [p.point_id for p in read_spec(tmp_path / "spec.toml").points()] == [
        p.point_id for p in points
    ]
    args = points[-1].namespace(tmp_path / "run")
    assert (args.kp, args.latency, args.quiet, args.no_plots) == (1.0, 2, True, True)


def test_run_axes_option_is_control_axes_beside_the_axes_table(tmp_path):
    spec = read_spec(
        write(tmp_path, 'scene = "diamond"\ncontrol_axes = "x,z"\n[axes]\nkp = [0.5, 1.0]\n')
    )
    assert spec.size == 2
    assert all(p.options["control_axes"] == "x,z" for p in spec.points())
    assert spec.points()[0].namespace(tmp_path / "run").control_axes == "x,z"


def test_num_range_includes_both_ends(tmp_path):
    spec = read_spec(
        write(tmp_path, 'scene = "diamond"\n[axes]\nkp = {start = 0.5, stop = 1.5, num = 3}\n')
    )
    assert spec.axes["kp"] == [0.5, 1.0, 1.5]


@pytest.mark.parametrize(
    ("text", "reason"),
    [
        ('scene = "diamond"\nkq = 0.5\n', "spec.toml:2: unknown key 'kq'"),
        ('scene = "diamond"\nrobot = "dxl.toml"\n', "spec.toml:2: unknown key 'robot'"),
        (
            'scene = "diamond"\n[axes]\n\nlatncy = [0, 1]\n',
            "spec.toml:4: unknown key '[axes] latncy'",
        ),
        (
            'scene = "diamond"\n[axes]\nkp = [0.5, -1]\n',
            "spec.toml:3: [axes] kp: must be a finite number > 0, got -1",
        ),
        ('scene = "diamond"\ncontroller = "pid"\n', "spec.toml:2: controller must be one of"),
        (
            'scene = "diamond"\nkp = 0.5\n[axes]\nkp = [1.0]\n',
            "spec.toml:4: 'kp' is both a fixed value and an axis",
        ),
        (
            'scene = "diamond"\n[axes]\nkp = {start = 1, stop = 2}\n',
            "spec.toml:3: [axes] kp range must have start, stop and one of num or step",
        ),
        ('scene = "diamond"\n[axes]\nseed = []\n', "spec.toml:3: [axes] seed is an empty list"),
        ('scene = "nowhere.toml"\n', "spec.toml:1: scene"),
        ("steps = 10\n", "the spec names no scene"),
        (
            'scene = "diamond"\n[sweep]\nstability_pts = 2\n',
            "spec.toml:3: unknown key '[sweep] stability_pts'",
        ),
        ('scene = "diamond"\np = 1.5\n', "--p must lie in the open interval (0, 1), got 1.5"),
        ('scene = "diamond"\nkp = 0.5\nkp = 0.6\n', "not valid TOML"),
    ],
)
def test_bad_spec_names_the_key(tmp_path, capsys, text, reason):
    path = write(tmp_path, text)
    with pytest.raises(SceneError) as err:
        read_spec(path)
    assert reason in str(err.value)
    assert str(path) in str(err.value)
    # the command line says the same in one line, no traceback, before starting any cluster
    assert main(["sweep", str(path), "--out", str(tmp_path / "out")]) == 2
    captured = capsys.readouterr()
    assert "Traceback" not in captured.err
    assert reason in captured.err.strip().splitlines()[-1]
