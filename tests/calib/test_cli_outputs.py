"""``jcor calibrate``: the rig file and the report folder checked before the footage is read."""

from __future__ import annotations

from calib.rigfile import write_rig
from jcor.cli import main
from synth_render.fixtures.rigs import four_camera_rig


def test_the_rig_onto_its_intrinsics_is_refused(tmp_path, capsys):
    cap = tmp_path / "cap"
    cap.mkdir()
    rig = write_rig(tmp_path / "rig.toml", four_camera_rig())
    before = rig.read_bytes()
    link = tmp_path / "same.toml"
    link.symlink_to(rig)
    for out in (rig, link):
        code = main(
            ["calibrate", str(cap), "--wand", "wand3", "--intrinsics", str(rig), "-o", str(out)]
        )
        err = capsys.readouterr().err
        assert code == 1 and f"-o {out}: is an input of this run" in err
    assert rig.read_bytes() == before


def test_report_folder_and_rig_suffix_are_checked(tmp_path, capsys):
    cap = tmp_path / "cap"
    cap.mkdir()
    board = "charuco:6x5:30:22:DICT_4X4_50"
    assert (
        main(
            [
                "calibrate",
                str(cap),
                "--board",
                board,
                "-o",
                str(tmp_path / "r.toml"),
                "--report",
                str(cap),
            ]
        )
        == 1
    )
    assert f"--report {cap}: is an input of this run" in capsys.readouterr().err
    assert main(["calibrate", str(cap), "--board", board, "-o", str(tmp_path / "rig.txt")]) == 1
    err = capsys.readouterr().err
    assert "rig.txt: unknown file type '.txt'; use .toml, .yaml, .yml, .json, .xml" in err
    assert main(["calibrate", str(cap), "--board", board, "-o", str(cap / "rig.toml")]) == 1
    assert "lies inside the input folder" in capsys.readouterr().err


def test_an_interrupted_calibration_leaves_the_previous_rig(tmp_path, capsys, monkeypatch):
    import recon.frames
    import recon.observations

    cap = tmp_path / "cap"
    cap.mkdir()
    out = tmp_path / "rig.toml"
    out.write_text("previous")

    def interrupted(*a, **kw):
        assert (tmp_path / ".rig.toml.jcor-lock").exists()  # held for the whole run
        raise KeyboardInterrupt

    monkeypatch.setattr(recon.observations, "camera_names", lambda capture: ["left"])
    monkeypatch.setattr(recon.frames, "open_capture", interrupted)
    board = "charuco:6x5:30:22:DICT_4X4_50"
    assert main(["calibrate", str(cap), "--board", board, "-o", str(out)]) == 130
    assert f"interrupted; nothing was written; {out} unchanged" in capsys.readouterr().err
    assert out.read_text() == "previous"
    assert [p.name for p in tmp_path.iterdir() if ".jcor-" in p.name] == []
