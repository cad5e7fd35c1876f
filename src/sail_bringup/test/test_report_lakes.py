"""sail-report's lakes section on hand-made run summaries: the table's cells, the lakes together, the figure."""

import json

import numpy as np
from sail_bringup.exp_evaluate import wilson_interval
from sail_bringup.report import Run
from sail_bringup.report_lakes import lake_rows, lake_summary, write_lakes_report, zero_shot_lines


def in_a_row(clean: int, rounds: int, ratio: float | None) -> dict:
    return {"clean": clean, "rounds": rounds, "rate": clean / rounds, "interval": wilson_interval(clean, rounds),
            "steps_ratio_to_teacher": ratio}


def lake_run(tmp_path, lake: int, clean: int, ratio: float, wind_clean: int, taught: int) -> Run:
    robots = {"success_rate": 1.0, "success_interval": wilson_interval(20, 20), "successes": 20, "rounds": 20,
              "in_a_row": in_a_row(clean, 100, ratio)}
    summary = {"run": f"bc_takeover_lake{lake}_seed0", "steps": 300_000,
               "config": {"agent": {"m": 100, "seed": 0, "discretiser": "random"},
                          "trainer": {"label": f"bc_takeover_lake{lake}", "lake_seed": lake}},
               "takeover": {"takeovers": 10, "frames_in_control": taught},
               "evaluation": {"robots": robots, "held_out": {"wind": {"robots": {"in_a_row": in_a_row(
                   wind_clean, 100, 1.0)}}}}}
    folder = tmp_path / summary["run"]
    folder.mkdir()
    (folder / "summary.json").write_text(json.dumps(summary))
    return Run(folder, summary, np.zeros((0, 2)))


def test_each_lake_is_a_row_and_the_lakes_together_count_the_targets(tmp_path):
    runs = [lake_run(tmp_path, 1001, 95, 1.10, 90, 150_000), lake_run(tmp_path, 1000, 100, 1.30, 80, 60_000),
            lake_run(tmp_path, 1002, 85, 1.00, 70, 3_000)]
    rows, pooled = lake_rows(runs)
    lo, hi = wilson_interval(100, 100)
    assert rows[0] == (f"| bc_takeover_lake1000 | 1000 | 0 | 100% [84%, 100%] | 100% [{lo:.0%}, {hi:.0%}] (100/100) "
                       f"| 1.30 | 80% [71%, 87%] (80/100) | 20% |")
    assert [row.split(" | ")[1] for row in rows] == ["1000", "1001", "1002"]
    assert pooled["clean"] == 280 and pooled["rounds"] == 300 and pooled["wind_clean"] == 240
    summary = lake_summary(pooled)
    assert summary[0] == "- lakes with >= 90% clean rounds in a row: 2 of 3; and within 1.25x the teacher's frames " \
                         "too: 1 of 3"
    assert summary[1] == "- median clean rounds in a row over the lakes: 95.0%; median frames ratio 1.10"
    lo, hi = wilson_interval(280, 300)
    assert summary[2] == f"- pooled clean rounds in a row: 93.3% [{lo:.1%}, {hi:.1%}] (280/300)"


def test_the_section_draws_the_figure_and_lists_a_zero_shot_run(tmp_path):
    runs = [lake_run(tmp_path, 1000, 100, 1.1, 100, 1)]
    zero = lake_run(tmp_path, 7, 100, 1.0, 100, 1)
    zero.summary["config"]["trainer"] = {"label": "bc_takeover", "train_lakes": list(range(60))}
    zero.summary["run"] = "bc_takeover_seed0"
    zero.summary["evaluation"]["held_out_lakes"] = {"lakes": [1000, 1019], "success_rate": 0.5,
                                                    "success_interval": wilson_interval(5, 10),
                                                    "in_a_row": in_a_row(40, 50, 1.2)}
    lines = write_lakes_report([*runs, zero], tmp_path)
    assert (tmp_path / "lakes.png").stat().st_size > 1000
    assert "![lakes](lakes.png)" in lines
    assert zero_shot_lines([zero]) == [
        "- bc_takeover_seed0: trained on 60 lakes (0..59), evaluated on 2 others (1000..1019): clean first rounds "
        f"50% [{wilson_interval(5, 10)[0]:.0%}, {wilson_interval(5, 10)[1]:.0%}], clean rounds in a row 80% "
        f"[{wilson_interval(40, 50)[0]:.0%}, {wilson_interval(40, 50)[1]:.0%}] (40/50), frames 1.20x the teacher's"]
