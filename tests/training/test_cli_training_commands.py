"""The training package's ``protores`` subcommands as a user meets them: help text that
shows the defaults, the old refinement flag, and clean errors for a bad skeleton."""
from __future__ import annotations

import argparse
import pytest

from protores.cli import main

pytest.importorskip("protores_training")


def _help(capsys, *command):
    with pytest.raises(SystemExit) as exited:
        main([*command, "--help"])
    assert exited.value.code == 0
    return " ".join(capsys.readouterr().out.split())


def test_every_train_option_with_a_default_shows_it():
    from protores_training import train

    parser = argparse.ArgumentParser()
    train.configure_parser(parser)
    for action in parser._actions:
        if not action.option_strings or action.required or action.nargs == 0:
            continue  # help, required options and flags have no default to show
        assert "default" in (action.help or ""), action.option_strings[0]


def test_data_info_and_bench_make_explain_themselves(capsys):
    info = _help(capsys, "data", "info")
    assert "frame counts" in info and "dataset folder made by 'protores data build'" in info
    make = _help(capsys, "evalset", "make")
    assert "accuracy test files" in make and "eval_set.json" in make


def test_eval_refine_iterations_and_its_old_name():
    from protores_training import evaluate

    parser = argparse.ArgumentParser()
    evaluate.configure_parser(parser)
    base = ["--eval-sets", "b"]
    assert parser.parse_args(base).refine_iterations == 0
    assert parser.parse_args(base + ["--refine-iterations", "5"]).refine_iterations == 5
    assert "--refine " not in " ".join(parser.format_help().split())


def test_a_bvh_with_a_bad_skeleton_is_a_clean_cli_error(tmp_path, capsys):
    """SkeletonError is a ProtoresError: a BVH with two joints of one name is one error
    line and exit 2, not a traceback."""
    bvh_dir = tmp_path / "bvh"
    bvh_dir.mkdir()
    leg = ("  JOINT leg\n  {{\n    OFFSET 0 {y} 0\n    CHANNELS 3 Zrotation Xrotation Yrotation\n"
           "    End Site\n    {{\n      OFFSET 0 {y} 0\n    }}\n  }}\n")
    (bvh_dir / "twins.bvh").write_text(
        "HIERARCHY\nROOT hip\n{\n  OFFSET 0 0 0\n"
        "  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
        + leg.format(y=-10) + leg.format(y=10) + "}\nMOTION\nFrames: 2\nFrame Time: 0.0333333\n"
        + "0 90 0 0 0 0 0 0 0 0 0 0\n" * 2)
    code = main(["data", "build", "--bvh", str(bvh_dir), "--out", str(tmp_path / "out"), "--quiet"])
    out, err = capsys.readouterr()
    assert code == 2
    assert err.splitlines() == ["protores data: error: duplicate joint names: ['leg']"]
    assert not (tmp_path / "out").exists()
