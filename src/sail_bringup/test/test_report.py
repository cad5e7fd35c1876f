"""sail-report on a small set of short runs: every figure and the report, with the runs' numbers in it."""

from __future__ import annotations

import json

import numpy as np
import pytest
from sail_agent.core import AgentConfig, SharedAgent, s_star_construction
from sail_bringup.exp_config import ExperimentConfig, TrainerConfig
from sail_bringup.exp_files import CHECKPOINT_NAME, SUMMARY_NAME
from sail_bringup.experiment import run_one
from sail_bringup.report import PAPER_RESULTS, load_runs, main, s_star_pairs, slope_table, write_report

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def tiny_config(m: int, seed: int, discretiser: str = "random") -> ExperimentConfig:
    agent = AgentConfig(m=m, seed=seed, total_steps=20_000, teach_rounds=2, anchor_steps=5_000,
                        discretiser=discretiser)
    trainer = TrainerConfig(track_last_steps=2_000, evaluate_rounds=1, evaluate_max_steps=2_000)
    return ExperimentConfig(agent=agent, trainer=trainer)


@pytest.fixture(scope="module")
def runs_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs")
    for m, seed, d in ((10, 0, "random"), (20, 0, "random"), (20, 1, "random"), (10, 0, "kmeans")):
        assert run_one(tiny_config(m, seed, d), out)["status"] == "trained"
    return out


def test_report_writes_every_figure_and_the_markdown(runs_dir, tmp_path):
    report = write_report(runs_dir, tmp_path)
    expected = ["fig6_slope_vs_m.png"] + [f"fig{n}_{kind}_{d}.png" for n, kind in
                                          ((5, "summed_reward"), (7, "entropy"), (9, "nearness"), (1, "scene"))
                                          for d in ("random", "kmeans")]
    for name in expected:
        data = (tmp_path / name).read_bytes()
        assert data.startswith(PNG_MAGIC) and len(data) > 10_000, name
    text = report.read_text()
    for name in expected:
        assert f"]({name})" in text
    assert "0.04607 +- 0.02027" in text and "-474,947 +- 39,821" in text  # the paper's m = 10 row
    summary = json.loads((runs_dir / "random_m020_seed0" / SUMMARY_NAME).read_text())
    assert f"| random_m020_seed0 | {summary['steps']:,} | {summary['regression']['slope']:.5f} |" in text
    assert "| random_m020_seed1 | 1 |" in text  # its evaluation row


def test_slope_table_is_mean_and_sd_over_seeds_beside_the_paper(runs_dir):
    runs = load_runs(runs_dir)
    assert [(r.discretiser, r.m, r.seed) for r in runs] == [("kmeans", 10, 0), ("random", 10, 0),
                                                           ("random", 20, 0), ("random", 20, 1)]
    slopes = [r.summary["regression"]["slope"] for r in runs if r.discretiser == "random" and r.m == 20]
    row = next(line for line in slope_table(runs) if line.startswith("| 20 |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[1] == f"{PAPER_RESULTS[20][0]:.5f} +- {PAPER_RESULTS[20][1]:.5f}"
    assert cells[6] == f"{np.mean(slopes):.5f} +- {np.std(slopes, ddof=1):.5f}" and cells[8] == "2"


def test_s_star_pairs_follow_the_agents_construction(runs_dir):
    runs = [r for r in load_runs(runs_dir) if r.discretiser == "random"]
    pairs = s_star_pairs(runs)
    assert len(pairs) == 2  # the m = 10 run against each m = 20 run
    small = SharedAgent.load(runs_dir / "random_m010_seed0" / CHECKPOINT_NAME)
    large = SharedAgent.load(runs_dir / "random_m020_seed1" / CHECKPOINT_NAME)
    expected = s_star_construction(small.discretiser.generators, small.q, large.discretiser.generators, large.q,
                                   small.config.beta)
    got = next(p["result"] for p in pairs if p["large"].seed == 1)
    assert got.s_star == expected.s_star
    np.testing.assert_array_equal(got.members, expected.members)


def test_cli_writes_into_the_runs_folder_and_refuses_an_empty_one(runs_dir, tmp_path, capsys):
    assert main([str(runs_dir)]) == 0
    assert (runs_dir / "report.md").exists() and (runs_dir / "fig6_slope_vs_m.png").exists()
    assert main([str(tmp_path)]) == 2
    assert "no finished runs" in capsys.readouterr().err
