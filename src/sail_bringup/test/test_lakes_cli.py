"""Generated lakes on the command line: sail-experiment's and sail-demo's --lake SEED, and sail-lake's files and
picture. Lake seeds 1000-1019 are the evaluation's: never drawn here."""

import pytest
from sail_bringup.exp_config import ExperimentConfig, config_from_args
from sail_bringup.experiment import build_parser
from sail_bringup.lakes import main
from sail_sim.core import Course, WorldConfig, default_course
from sail_teleop.core import sailable_lake

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def test_lake_gives_the_runs_course_and_is_recorded():
    args = build_parser().parse_args(["--out", "unused", "--lake", "12", "--world-contact-resets-to-start", "true"])
    config = config_from_args(args, m=10, seed=0, discretiser="random")
    lake = sailable_lake(12, WorldConfig(contact_resets_to_start=True))
    assert config.course == lake.to_dict() and config.make_course() == lake.course
    assert config.trainer.lake_seed == 12 and config.as_dict()["trainer"]["lake_seed"] == 12
    assert ExperimentConfig.from_dict(config.as_dict()).as_dict() == config.as_dict()
    other_seed = config_from_args(args, m=20, seed=1, discretiser="kmeans")
    assert other_seed.course == config.course  # a grid's runs sail one lake, whatever their seeds


def test_without_lake_a_runs_files_are_as_before():
    args = build_parser().parse_args(["--out", "unused"])
    config = config_from_args(args, m=10, seed=0, discretiser="random")
    assert config.trainer.lake_seed is None and "lake_seed" not in config.as_dict()["trainer"]
    assert config.course == default_course().to_dict()


def test_lake_and_course_exclude_each_other(capsys):
    with pytest.raises(SystemExit):
        build_parser().parse_args(["--out", "unused", "--lake", "5", "--course", "x.yaml"])
    assert "not allowed with argument" in capsys.readouterr().err


def test_sail_lake_writes_a_course_file_that_reads_back_as_the_lake(tmp_path, capsys):
    out = tmp_path / "lake.yaml"
    assert main(["3", "--out", str(out)]) == 0
    lake = sailable_lake(3)
    assert Course.from_yaml(out) == lake.course
    assert out.read_text().startswith(f"# Generated lake: seed 3, draw {lake.attempt} ")
    assert f"seed 3: draw {lake.attempt}" in capsys.readouterr().out


def test_sail_lake_writes_a_folder_and_a_picture(tmp_path):
    png = tmp_path / "lakes.png"
    assert main(["3", "12", "--out", str(tmp_path / "lakes"), "--png", str(png), "--contact-resets"]) == 0
    for seed in (3, 12):
        lake = sailable_lake(seed, WorldConfig(contact_resets_to_start=True))
        assert Course.from_yaml(tmp_path / "lakes" / f"lake_{seed}.yaml") == lake.course
    assert png.read_bytes()[:8] == PNG_MAGIC


def test_sail_lake_refuses_two_lakes_for_one_file(tmp_path, capsys):
    assert main(["3", "4", "--out", str(tmp_path / "one.yaml")]) == 2
    assert "one file holds one lake, got 2 seeds" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["3"])  # nothing to write


def test_demo_lake_is_written_to_the_run_folder_in_the_demos_world(tmp_path):
    from sail_bringup.demo import parse_args, write_lake

    with pytest.raises(SystemExit):
        parse_args(["--lake", "5", "--course", "x.yaml"])
    with pytest.raises(SystemExit):
        parse_args(["--lake", "5", "--hardware-replay"])
    assert parse_args(["--lake", "5"]).lake == 5
    path = write_lake(12, True, tmp_path)
    assert path == tmp_path / "lake.yaml"
    assert Course.from_yaml(path) == sailable_lake(12, WorldConfig(contact_resets_to_start=True)).course
