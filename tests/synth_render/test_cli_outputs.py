"""``jcor render``/``validate``/``demo``: output folders built beside and swapped in whole."""

import pytest

from jcor.cli import main
from jcor.outputs import MARKER

SMALL = (
    "[motion]\ncycles = 1\ncycle_s = 0.25\nrate_hz = 8\n"
    "[rig]\nwidth_px = 160\nheight_px = 128\nfocal_px = 250\n"
    "[render]\nsupersample = 1\n"
    "[captures]\nboard_frames = 1\nwand_frames = 2\nstatic_frames = 0\n"
)


def siblings(tmp_path):
    return [p.name for p in tmp_path.iterdir() if ".jcor-" in p.name]


@pytest.fixture
def scene(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(SMALL)
    return p


def test_render_into_a_non_empty_folder_needs_overwrite(scene, tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    assert main(["render", str(scene), "-o", str(out)]) == 1
    err = capsys.readouterr().err
    assert f"-o {out}: the folder is not empty; choose a new folder, or pass --overwrite" in err
    assert (out / "notes.txt").read_text() == "mine"
    assert main(["render", str(scene), "-o", str(scene)]) == 1
    assert "is an input of this run" in capsys.readouterr().err


def test_a_failed_render_leaves_the_previous_folder_as_it_was(scene, tmp_path, capsys, monkeypatch):
    import synth_render.capture

    out = tmp_path / "out"
    out.mkdir()
    (out / "rig.toml").write_text("previous")

    def half(scene, root, **kw):
        (root / "trial").mkdir()
        (root / "rig.toml").write_text("half")
        raise KeyboardInterrupt

    monkeypatch.setattr(synth_render.capture, "render_capture", half)
    assert main(["render", str(scene), "-o", str(out), "--overwrite"]) == 130
    assert f"interrupted; nothing was written; {out}" in capsys.readouterr().err
    assert [p.name for p in out.iterdir()] == ["rig.toml"]
    assert (out / "rig.toml").read_text() == "previous" and siblings(tmp_path) == []


@pytest.mark.render
def test_render_overwrite_replaces_the_previous_render(scene, tmp_path, gl_context):
    out = tmp_path / "out"
    out.mkdir()
    (out / "stale.png").write_bytes(b"old")
    assert main(["render", str(scene), "-o", str(out), "--no-progress", "--overwrite"]) == 0
    assert not (out / "stale.png").exists() and (out / "truth" / "truth.json").is_file()
    assert len(list((out / "trial" / "cam3").glob("*.png"))) == 2
    assert (out / MARKER).is_file() and siblings(tmp_path) == []


@pytest.fixture
def fake_validation(monkeypatch):
    """run_validation and its report replaced by a few files, to test the folder handling."""
    import synth_render.validate
    import synth_render.validate_cli
    import synth_render.validation_report

    def run_validation(scene, out, options, scene_source):
        (out / "trials").mkdir(parents=True)
        (out / "trials" / "trial_1.c3d").write_bytes(b"c3d")
        return out

    def write_report(v):
        (v / "report.md").write_text("report")
        (v / "validation.json").write_text("{}")
        return [v / "report.md", v / "validation.json"]

    monkeypatch.setattr(synth_render.validate, "run_validation", run_validation)
    monkeypatch.setattr(synth_render.validation_report, "write_report", write_report)
    monkeypatch.setattr(synth_render.validate_cli, "print_summary", lambda v: None)


def test_demo_replaces_its_own_previous_output_without_a_flag(fake_validation, tmp_path, capsys):
    out = tmp_path / "jcor-demo"
    assert main(["demo", "-o", str(out), "--no-progress"]) == 0
    (out / "trials" / "trial_1.c3d").write_bytes(b"old run")
    assert main(["demo", "-o", str(out), "--no-progress"]) == 0
    assert (out / "trials" / "trial_1.c3d").read_bytes() == b"c3d"
    assert f"report: {out / 'report.md'}" in capsys.readouterr().out
    assert (out / MARKER).read_text() == "written by jcor demo\n" and siblings(tmp_path) == []
    # and jcor validate accepts the demo's folder too
    assert main(["validate", str(tmp_path / "missing.toml"), "-o", str(out)]) == 1
    assert "the folder is not empty" not in capsys.readouterr().err


def test_validate_and_demo_refuse_a_folder_that_is_not_theirs(
    fake_validation, scene, tmp_path, capsys
):
    out = tmp_path / "thesis"
    out.mkdir()
    (out / "chapter1.tex").write_text("mine")
    for args in (["demo"], ["validate", str(scene)]):
        assert main([*args, "-o", str(out)]) == 1
        err = capsys.readouterr().err
        assert f"-o {out}: the folder is not empty and is not a previous output of jcor " in err
    assert [p.name for p in out.iterdir()] == ["chapter1.tex"]
