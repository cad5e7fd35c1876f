"""sail-report's section of runs on generated lakes: per-lake runs (``--lake``, ``--grid lakes``) and runs
trained on many lakes, evaluated on lakes they never sailed (``--train-lakes``, ``--evaluate-lakes``).

Per lake: the robots' clean first rounds and clean rounds in a row (``evaluate_rounds_in_a_row``, each with its
95 % Wilson interval), the frames of those rounds against the scripted teacher's from the same starts, the
same under wind shifts and gusts, and the share of the training frames in which the teacher sailed a robot;
then the lakes together: how many reach 90 % clean rounds in a row, the median, the pooled rate, the lakes
within 1.25x the teacher's frames. A figure draws each lake's rate in a row with its interval.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from sail_bringup.exp_evaluate import wilson_interval

TARGET_CLEAN = 0.9  # a lake learnt: this share of its rounds in a row clean
TARGET_FRAMES_RATIO = 1.25  # ...in at most this many times the teacher's frames


def lake_seed(run) -> int | None:
    return run.summary["config"]["trainer"].get("lake_seed")


def trained_on_lakes(run) -> bool:
    return bool(run.summary["config"]["trainer"].get("train_lakes"))


def _in_a_row(robots: dict | None) -> dict:
    return (robots or {}).get("in_a_row") or {}


def _rate_cell(figure: dict) -> str:
    if figure.get("rate") is None:
        return "-"
    lo, hi = figure["interval"]
    return f"{figure['rate']:.0%} [{lo:.0%}, {hi:.0%}] ({figure['clean']}/{figure['rounds']})"


def _first_cell(robots: dict | None) -> str:
    if not robots or robots.get("success_rate") is None:
        return "-"
    lo, hi = robots["success_interval"]
    return f"{robots['success_rate']:.0%} [{lo:.0%}, {hi:.0%}]"


def _taught_share(run) -> str:
    takeover = run.summary.get("takeover")
    steps = run.summary.get("steps") or 0
    return f"{takeover['frames_in_control'] / steps:.0%}" if takeover and steps else "-"


def lake_rows(runs: list) -> tuple[list[str], dict]:
    """The table's rows, one per run, and the pooled counts."""
    rows, pooled = [], {"rates": [], "ratios": [], "clean": 0, "rounds": 0, "wind_clean": 0, "wind_rounds": 0}
    for r in sorted(runs, key=lambda r: (r.label, lake_seed(r), r.seed)):
        ev = r.summary.get("evaluation") or {}
        robots, wind = ev.get("robots"), ((ev.get("held_out") or {}).get("wind") or {}).get("robots")
        row, wind_row = _in_a_row(robots), _in_a_row(wind)
        ratio = row.get("steps_ratio_to_teacher")
        rows.append(f"| {r.label} | {lake_seed(r)} | {r.seed} | {_first_cell(robots)} | {_rate_cell(row)} | "
                    f"{'-' if ratio is None else f'{ratio:.2f}'} | {_rate_cell(wind_row)} | {_taught_share(r)} |")
        if row.get("rate") is not None:
            pooled["rates"].append(row["rate"])
            pooled["ratios"].append(ratio if ratio is not None else np.inf)
            pooled["clean"] += row["clean"]
            pooled["rounds"] += row["rounds"]
        if wind_row.get("rate") is not None:
            pooled["wind_clean"] += wind_row["clean"]
            pooled["wind_rounds"] += wind_row["rounds"]
    return rows, pooled


def _pooled_line(clean: int, rounds: int) -> str:
    if not rounds:
        return "-"
    lo, hi = wilson_interval(clean, rounds)
    return f"{clean / rounds:.1%} [{lo:.1%}, {hi:.1%}] ({clean}/{rounds})"


def lake_summary(pooled: dict) -> list[str]:
    rates, ratios = np.array(pooled["rates"]), np.array(pooled["ratios"])
    if not len(rates):
        return []
    learnt = int(np.sum((rates >= TARGET_CLEAN) & (ratios <= TARGET_FRAMES_RATIO)))
    return [f"- lakes with >= {TARGET_CLEAN:.0%} clean rounds in a row: {int(np.sum(rates >= TARGET_CLEAN))} of "
            f"{len(rates)}; and within {TARGET_FRAMES_RATIO}x the teacher's frames too: {learnt} of {len(rates)}",
            f"- median clean rounds in a row over the lakes: {np.median(rates):.1%}; median frames ratio "
            f"{np.median(ratios):.2f}",
            f"- pooled clean rounds in a row: {_pooled_line(pooled['clean'], pooled['rounds'])}",
            f"- pooled under wind shifts and gusts: {_pooled_line(pooled['wind_clean'], pooled['wind_rounds'])}"]


def fig_lakes(runs: list, out: Path) -> Path:
    """Each lake's clean rounds in a row (95 % Wilson interval) and frames ratio to the teacher's."""
    runs = sorted(runs, key=lambda r: (lake_seed(r), r.seed))
    rows = [_in_a_row((r.summary.get("evaluation") or {}).get("robots")) for r in runs]
    x = np.arange(len(runs))
    rate = np.array([row.get("rate") or 0.0 for row in rows])
    lo = np.array([(row.get("interval") or (0.0, 0.0))[0] for row in rows])
    hi = np.array([(row.get("interval") or (0.0, 0.0))[1] for row in rows])
    fig, ax = plt.subplots(figsize=(max(6.0, 0.45 * len(runs) + 2), 4.2))
    ax.bar(x, rate, color="tab:blue", alpha=0.7, label="clean rounds in a row")
    yerr = np.maximum(0.0, [rate - lo, hi - rate])  # an interval's end may round past its rate
    ax.errorbar(x, rate, yerr=yerr, fmt="none", ecolor="black", capsize=2, lw=0.8)
    ax.axhline(TARGET_CLEAN, color="grey", lw=0.8, ls="--")
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("clean share of the rounds in a row")
    ax.set_xticks(x, [str(lake_seed(r)) for r in runs], rotation=90, fontsize=7)
    ax.set_xlabel("lake seed")
    twin = ax.twinx()
    twin.plot(x, [row.get("steps_ratio_to_teacher") or np.nan for row in rows], "o", color="tab:red", ms=4,
              label="frames / teacher's")
    twin.axhline(TARGET_FRAMES_RATIO, color="tab:red", lw=0.8, ls=":")
    twin.set_ylabel("frames per round / teacher's", color="tab:red")
    ax.set_title("Each lake learnt on its own: robots round after round")
    fig.tight_layout()
    path = out / "lakes.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def zero_shot_lines(runs: list) -> list[str]:
    """Runs trained on many lakes: their pooled figures on the lakes they never sailed."""
    lines = []
    for r in runs:
        ev = r.summary.get("evaluation") or {}
        pooled = ev.get("held_out_lakes")
        if not pooled:
            continue
        trained = r.summary["config"]["trainer"]["train_lakes"]
        lines.append(f"- {r.name}: trained on {len(trained)} lakes ({trained[0]}..{trained[-1]}), evaluated on "
                     f"{len(pooled['lakes'])} others ({pooled['lakes'][0]}..{pooled['lakes'][-1]}): clean first "
                     f"rounds {_first_cell(pooled)}, clean rounds in a row {_rate_cell(_in_a_row(pooled))}, frames "
                     f"{_in_a_row(pooled).get('steps_ratio_to_teacher') or float('nan'):.2f}x the teacher's")
    return lines


def write_lakes_report(runs: list, out: Path) -> list[str]:
    """The lakes section of report.md (and its figure)."""
    per_lake = [r for r in runs if lake_seed(r) is not None]
    lines = ["## Generated lakes", ""]
    if per_lake:
        rows, pooled = lake_rows(per_lake)
        path = fig_lakes(per_lake, out)
        lines += ["Each run trained and evaluated on its own lake; clean: a round completed without touching the "
                  "boundary, greedy, from varied starts; 95 % Wilson intervals; frames per round against the "
                  "scripted teacher's from the same starts; taught: training frames in which the teacher sailed "
                  "a robot.", "",
                  "| learner | lake | seed | clean first rounds | clean rounds in a row | frames / teacher's | "
                  "in a row, wind shifts and gusts | taught |", "|" + " --- |" * 8, *rows, "",
                  *lake_summary(pooled), "", f"![lakes]({path.name})", ""]
    zero = zero_shot_lines([r for r in runs if trained_on_lakes(r)])
    if zero:
        lines += ["### Trained on many lakes, evaluated on others", "", *zero, ""]
    return lines
