"""sail-report DIR: the paper's figures (PNG) and a markdown report from the runs under DIR.

Figures, in the manner of the paper:

- ``fig5_summed_reward_<discretiser>.png``: summed reward of the three boats per 10,000 steps
  against steps, m = 10, 20, 50 and m = 100, 200, 500 in two panels (paper Fig. 5);
- ``fig6_slope_vs_m.png``: the regression slope against m, mean and spread over seeds, beside
  the paper's values (Fig. 6);
- ``fig7_entropy_<discretiser>.png``: histograms of the action-selection entropy over S*_large
  (the large-m run's states in the Voronoi cell of s*, the small-m run's state of least
  entropy), H(s*) marked by a red arrow, for every pair of seeds (Fig. 7);
- ``fig9_nearness_<discretiser>.png``: l+(theta) and l-(theta) rebuilt by the inverse Fourier
  series from one generator of an m = 100 run (its most decided state), with the apparent
  wind (Fig. 9);
- ``fig1_scene_<discretiser>.png``: the course with the boats' tracks, the last training
  frames and the first evaluation round (Fig. 1).

``report.md`` holds the slope and intercept table beside the paper's, the evaluation table,
the S* entropies and the per-run details. Runs of the learners grid (a ``label``) get their own
section instead: the learner table (clean rounds with 95 % Wilson intervals, frames against the
teacher's, the held-out conditions) and ``learning_curve.png``.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
import json
import math
from pathlib import Path
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from sail_agent.core import LEARNERS as LEARNER_ORDER  # noqa: E402
from sail_agent.core import SharedAgent, s_star_construction  # noqa: E402
from sail_perception.core import NearnessFourier, PerceptionConfig  # noqa: E402
from sail_sim.core import Course  # noqa: E402

from sail_bringup.exp_files import CHECKPOINT_NAME, CSV_NAME, SUMMARY_NAME, TRACKS_NAME  # noqa: E402
from sail_bringup.report_lakes import lake_seed, trained_on_lakes, write_lakes_report

# The paper's results (NOTES.md): m -> (slope mean, sd, intercept mean, sd) over its two runs.
PAPER_RESULTS = {
    10: (0.04607, 0.02027, -474_947, 39_821),
    20: (0.02899, 0.00251, -430_284, 99_984),
    50: (0.01975, 0.00019, -480_563, 83_760),
    100: (0.02331, 0.02868, -489_586, 73_007),
    200: (-0.00047, 0.03219, -500_849, 78_099),
    500: (-0.06096, 0.02676, -440_724, 80_421),
}
PAPER_H_S_STAR = (1.200, 1.268)
DISCRETISER_COLOURS = {"random": "tab:blue", "kmeans": "tab:orange"}
BOAT_COLOURS = ("tab:blue", "tab:red", "tab:orange", "tab:purple", "tab:brown")


@dataclass
class Run:
    folder: Path
    summary: dict
    rows: np.ndarray  # (n, 2) step, summed reward

    @property
    def m(self) -> int:
        return self.summary["config"]["agent"]["m"]

    @property
    def seed(self) -> int:
        return self.summary["config"]["agent"]["seed"]

    @property
    def discretiser(self) -> str:
        return self.summary["config"]["agent"]["discretiser"]

    @property
    def name(self) -> str:
        return self.summary["run"]

    @property
    def label(self) -> str:
        """The learner variant of the learners grid ('' for a run of the paper's grid)."""
        return self.summary["config"]["trainer"].get("label", "")

    def agent(self) -> SharedAgent:
        return SharedAgent.load(self.folder / CHECKPOINT_NAME)


def load_runs(root: str | Path) -> list[Run]:
    """Every finished run (a folder with summary.json) under ``root``, sorted by discretiser, m, seed."""
    runs = []
    for path in sorted(Path(root).rglob(SUMMARY_NAME)):
        summary = json.loads(path.read_text())
        rows = np.loadtxt(path.parent / CSV_NAME, delimiter=",", skiprows=1, ndmin=2).reshape(-1, 2)
        runs.append(Run(path.parent, summary, rows))
    return sorted(runs, key=lambda r: (r.discretiser, r.m, r.seed))


def _by(runs: list[Run], key) -> dict:
    out: dict = {}
    for r in runs:
        out.setdefault(key(r), []).append(r)
    return out


def _mean_sd(values: list[float]) -> tuple[float, float]:
    a = np.asarray(values, dtype=np.float64)
    return float(a.mean()), float(a.std(ddof=1)) if len(a) > 1 else float("nan")


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


# --- figures ------------------------------------------------------------------------------------

def fig_summed_reward(runs: list[Run], discretiser: str, out: Path) -> Path:
    """Fig. 5: summed reward per window against steps, small m and large m in two panels."""
    fig, axes = plt.subplots(1, 2, figsize=(13, 4.8), sharey=True)
    ms = sorted({r.m for r in runs})
    cmap = plt.get_cmap("viridis")
    colour = {m: cmap(i / max(1, len(ms) - 1)) for i, m in enumerate(ms)}
    for r in runs:
        ax = axes[0] if r.m <= 50 else axes[1]
        style = "-" if r.seed % 2 == 0 else "--"
        ax.plot(r.rows[:, 0], r.rows[:, 1], style, color=colour[r.m], lw=0.9, alpha=0.8,
                label=f"m = {r.m}, seed {r.seed}")
        reg = r.summary.get("regression")
        if reg:
            x = r.rows[[0, -1], 0]
            ax.plot(x, reg["intercept"] + reg["slope"] * x, ":", color=colour[r.m], lw=1.5)
    every = runs[0].summary["summed_reward"]["every_steps"] if runs else 10_000
    for ax, title in zip(axes, ("m = 10, 20, 50", "m = 100, 200, 500"), strict=True):
        ax.set_title(f"({'ab'[list(axes).index(ax)]}) summed reward, {title} ({discretiser} generators)")
        ax.set_xlabel("step (frames at 40 fps)")
        ax.grid(alpha=0.3)
        if ax.lines:
            ax.legend(fontsize=7, ncol=2, loc="lower right")
    axes[0].set_ylabel(f"summed reward of all boats per {every:,} steps")
    fig.suptitle("Fig. 5: steps and summed reward (dotted: linear regression)", fontsize=10)
    return _save(fig, out / f"fig5_summed_reward_{discretiser}.png")


def fig_slope_vs_m(runs: list[Run], out: Path) -> Path:
    """Fig. 6: slope against m, mean +- sd over seeds, beside the paper's."""
    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    paper_m = sorted(PAPER_RESULTS)
    ax.errorbar(paper_m, [PAPER_RESULTS[m][0] for m in paper_m], yerr=[PAPER_RESULTS[m][1] for m in paper_m],
                fmt="ks-", capsize=4, label="paper (mean +- sd of 2 runs)")
    for i, (disc, group) in enumerate(sorted(_by(runs, lambda r: r.discretiser).items())):
        by_m = _by([r for r in group if r.summary.get("regression")], lambda r: r.m)
        ms = sorted(by_m)
        stats = [_mean_sd([r.summary["regression"]["slope"] for r in by_m[m]]) for m in ms]
        shift = 1.0 + 0.04 * (i + 1)  # side by side on the log axis
        ax.errorbar([m * shift for m in ms], [s[0] for s in stats], yerr=[0 if math.isnan(s[1]) else s[1]
                                                                          for s in stats],
                    fmt="o-", capsize=4, color=DISCRETISER_COLOURS.get(disc), label=f"this project, {disc}")
        for m in ms:
            ax.plot([m * shift] * len(by_m[m]), [r.summary["regression"]["slope"] for r in by_m[m]], ".",
                    color=DISCRETISER_COLOURS.get(disc), alpha=0.5)
    ax.axhline(0.0, color="grey", lw=0.8)
    ax.set_xscale("log")
    ax.set_xticks(paper_m, [str(m) for m in paper_m])
    ax.set_xlabel("m, number of Voronoi generators (discrete states)")
    ax.set_ylabel("slope of the summed reward per window against step\n(reward per window, per step)")
    ax.set_title("Fig. 6: slope of the summed-reward regression against m")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, out / "fig6_slope_vs_m.png")


def s_star_pairs(runs: list[Run]) -> list[dict]:
    """The paper's S* construction for every (smallest-m run, largest-m run) pair of one discretiser."""
    ms = sorted({r.m for r in runs})
    if not ms:
        return []
    small = [r for r in runs if r.m == ms[0]]
    large = [r for r in runs if r.m == ms[-1]]
    pairs = []
    for s in small:
        sa = s.agent()
        for big in large:
            ba = big.agent()
            if sa.discretiser is None or ba.discretiser is None:
                continue
            result = s_star_construction(sa.discretiser.generators, sa.q, ba.discretiser.generators, ba.q,
                                         sa.config.beta)
            pairs.append({"small": s, "large": big, "result": result})
    return pairs


def fig_entropy(pairs: list[dict], discretiser: str, out: Path) -> Path:
    """Fig. 7: histogram of H over S*_large with H(s*) marked."""
    n = max(1, len(pairs))
    cols = min(2, n)
    rows = -(-n // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(6 * cols, 3.8 * rows), squeeze=False)
    bins = np.linspace(0.0, math.log2(3.0), 21)
    for ax, pair in zip(axes.flat, pairs, strict=False):
        res = pair["result"]
        ax.hist(res.member_entropy_bits, bins=bins, color="tab:grey", edgecolor="black")
        top = ax.get_ylim()[1]
        h = res.s_star_entropy_bits
        ax.annotate(f"H(s*) = {h:.3f}", xy=(h, 0), xytext=(min(max(h, 0.2), 1.35), top * 0.8), color="red",
                    ha="center",
                    arrowprops={"arrowstyle": "->", "color": "red", "lw": 2})
        ax.set_title(f"S*_{pair['large'].m} of seed {pair['large'].seed} (|S*| = {len(res.members)}), "
                     f"s* of m = {pair['small'].m} seed {pair['small'].seed}", fontsize=9)
        ax.set_xlabel("action-selection entropy H(s) (bits; max log2 3 = 1.585)")
        ax.set_ylabel("number of states")
        ax.set_xlim(0.0, math.log2(3.0) * 1.02)
    for ax in list(axes.flat)[len(pairs):]:
        ax.axis("off")
        ax.text(0.5, 0.5, "no pair of runs with partitions", ha="center", transform=ax.transAxes)
    fig.suptitle(f"Fig. 7: entropy histograms of S* ({discretiser} generators)", fontsize=10)
    return _save(fig, out / f"fig7_entropy_{discretiser}.png")


def pick_example_run(runs: list[Run]) -> Run:
    """The run closest to m = 100 (the paper's example), seed 0 first."""
    return min(runs, key=lambda r: (abs(math.log(r.m / 100.0)), r.seed))


def fig_nearness(run: Run, discretiser: str, out: Path) -> tuple[Path, dict]:
    """Fig. 9: nearness rebuilt from the most decided generator of a run, with the apparent wind."""
    agent = run.agent()
    perception = NearnessFourier(PerceptionConfig(**run.summary["config"]["perception"]))
    entropy = agent.learner.entropy()
    visited = np.flatnonzero(np.any(agent.q != 0.0, axis=1))
    state = int(visited[np.argmin(entropy[visited])]) if len(visited) else 0
    rebuilt = perception.reconstruct(agent.discretiser.generators[state], 360)
    theta = np.append(rebuilt.angles_rad, rebuilt.angles_rad[0])
    fig = plt.figure(figsize=(6.4, 6.4))
    ax = fig.add_subplot(projection="polar")
    ax.set_theta_zero_location("N")  # the bow up, angles counter-clockwise: port (left) is on the left
    ax.set_theta_direction(1)
    ax.plot(theta, np.append(rebuilt.target, rebuilt.target[0]), "-", color="tab:green", lw=2,
            label="l+(theta): nearness of the target area")
    ax.plot(theta, np.append(rebuilt.boundary, rebuilt.boundary[0]), ":", color="tab:red", lw=2,
            label="l-(theta): nearness of the boundary")
    r_max = max(1e-3, float(np.max([rebuilt.target.max(), rebuilt.boundary.max()]))) * 1.1
    wx, wy = rebuilt.apparent_wind
    came_from = math.atan2(-wy, -wx)  # the air flows (wx, wy): it comes from the opposite direction
    ax.annotate("", xy=(0.0, 0.0), xytext=(came_from, 0.9 * r_max),
                arrowprops={"arrowstyle": "-|>", "color": "tab:blue", "lw": 2.5, "mutation_scale": 25,
                            "shrinkA": 0, "shrinkB": 0})
    ax.plot([], [], color="tab:blue", lw=2.5, label=f"apparent wind, {math.hypot(wx, wy):.1f} m/s (towards the boat)")
    ax.set_rmax(r_max)
    ax.set_title(f"Fig. 9: state {state} of {run.name}\nQ = {agent.q[state, 0]:.1f} (left), "
                 f"{agent.q[state, 1]:.1f} (straight), {agent.q[state, 2]:.1f} (right); "
                 f"H = {entropy[state]:.3f} bits", fontsize=9)
    ax.legend(loc="lower center", bbox_to_anchor=(0.5, -0.28), fontsize=8)
    info = {"run": run.name, "state": state, "q": agent.q[state].tolist(), "entropy_bits": float(entropy[state])}
    return _save(fig, out / f"fig9_nearness_{discretiser}.png"), info


def fig_scene(run: Run, discretiser: str, out: Path) -> Path:
    """Fig. 1: the course, the wind, the starts and the boats' tracks."""
    config = run.summary["config"]
    course = Course.from_dict(config["course"])
    boats = config["trainer"]["boats"]
    with np.load(run.folder / TRACKS_NAME) as npz:
        tracks = {name: npz[name] for name in ("training", "evaluation") if name in npz.files}
        first_step = int(npz["training_first_step"])
    fig, axes = plt.subplots(len(tracks), 1, figsize=(10, 4.6 * len(tracks)), squeeze=False)
    wind_from = math.radians(config["world"]["true_wind_from_deg"])
    speed = config["world"]["true_wind_speed_mps"]
    for ax, (kind, track) in zip(axes[:, 0], tracks.items(), strict=True):
        b = np.vstack([course.boundary, course.boundary[:1]])
        ax.plot(b[:, 0], b[:, 1], "k-", lw=1.5, label="navigable area")
        for i, (name, target) in enumerate(zip(course.target_names, course.targets, strict=True)):
            t = np.vstack([target, target[:1]])
            ax.fill(t[:, 0], t[:, 1], color="tab:green", alpha=0.35, label="target areas" if i == 0 else None)
            ax.text(*target.mean(axis=0), name, ha="center", va="center", fontsize=9)
        for bi, name in enumerate(boats):
            xy = track[:, bi, :2].copy()
            jumps = np.flatnonzero(np.hypot(*np.diff(xy, axis=0).T) > 5.0)  # resets to the start: no line
            xy = np.insert(xy, jumps + 1, np.nan, axis=0)
            colour = BOAT_COLOURS[bi % len(BOAT_COLOURS)]
            ax.plot(xy[:, 0], xy[:, 1], "-", color=colour, lw=0.8, label=name)
            last = xy[np.isfinite(xy[:, 0])]
            if len(last):
                ax.plot(*last[-1], "o", color=colour, ms=6, mec="black")  # where the boat ended
        x0, x1 = course.boundary[:, 0].min(), course.boundary[:, 0].max()
        y1 = course.boundary[:, 1].max()
        tail = np.array([x0 + 0.12 * (x1 - x0), y1 + 8.0])
        flow = -np.array([math.cos(wind_from), math.sin(wind_from)]) * 12.0
        ax.annotate("", xy=tail + flow, xytext=tail, arrowprops={"arrowstyle": "->", "lw": 2, "color": "tab:blue"})
        ax.text(*(tail + np.array([2.0, 3.0])),
                f"true wind {speed:g} m/s from {config['world']['true_wind_from_deg']:g} deg (CCW from east)",
                fontsize=8, color="tab:blue")
        ax.plot(course.starts[:, 0], course.starts[:, 1], "k^", ms=6, label="starts")
        ax.set_aspect("equal")
        ax.set_xlabel("x east (m)")
        ax.set_ylabel("y north (m)")
        ax.grid(alpha=0.3)
        ax.set_ylim(course.boundary[:, 1].min() - 5, y1 + 18)
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=7)
        if kind == "training":
            ax.set_title(f"Fig. 1: scene of {run.name}, tracks of the last training frames (from step {first_step:,})",
                         fontsize=9)
        else:
            ax.set_title(f"{run.name}: tracks of the first greedy evaluation round (no updates)", fontsize=9)
    return _save(fig, out / f"fig1_scene_{discretiser}.png")


# --- the markdown report --------------------------------------------------------------------------

def _fmt(value, spec: str = ".5f") -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    return format(value, spec)


def slope_table(runs: list[Run]) -> list[str]:
    discretisers = sorted({r.discretiser for r in runs})
    header = "| m | paper slope | paper intercept | " + " | ".join(
        f"{d} slope | {d} intercept | {d} runs" for d in discretisers) + " |"
    lines = [header, "|" + " --- |" * (3 + 3 * len(discretisers))]
    ms = sorted(set(PAPER_RESULTS) | {r.m for r in runs})
    for m in ms:
        p = PAPER_RESULTS.get(m)
        cells = [str(m), f"{p[0]:.5f} +- {p[1]:.5f}" if p else "-", f"{p[2]:,} +- {p[3]:,}" if p else "-"]
        for d in discretisers:
            group = [r for r in runs if r.discretiser == d and r.m == m and r.summary.get("regression")]
            if not group:
                cells += ["-", "-", "0"]
                continue
            slope = _mean_sd([r.summary["regression"]["slope"] for r in group])
            intercept = _mean_sd([r.summary["regression"]["intercept"] for r in group])
            cells += [f"{slope[0]:.5f} +- {_fmt(slope[1])}", f"{intercept[0]:,.0f} +- {_fmt(intercept[1], ',.0f')}",
                      str(len(group))]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def evaluation_table(runs: list[Run]) -> list[str]:
    """Per run its first rounds' figures, and its clean rounds in a row when its summary has them (a column
    shown when some run's has); then each discretiser's robot rounds pooled over its runs."""
    in_a_row = any("in_a_row" in (r.summary.get("evaluation") or {}).get("robots", {}) for r in runs)
    extra = ["robots' clean rounds in a row"] if in_a_row else []
    lines = ["| " + " | ".join(["run", "rounds", "robots' success", *extra, "robots' completion",
                                "robots' steps per round", "teacher's success", "teacher's steps per round"]) + " |",
             "|" + " --- |" * (7 + len(extra))]
    for r in runs:
        ev = r.summary.get("evaluation")
        if not ev:
            continue
        rob, tea = ev["robots"], ev["teacher"]
        cells = [r.name, str(ev["rounds"]), _fmt(rob["success_rate"], ".0%"),
                 *([_in_a_row_rate(rob.get("in_a_row"))] if in_a_row else []), _fmt(rob["completion_rate"], ".0%"),
                 _fmt(rob["mean_steps_per_round"], ",.0f"), _fmt(tea["success_rate"], ".0%"),
                 _fmt(tea["mean_steps_per_round"], ",.0f")]
        lines.append("| " + " | ".join(cells) + " |")
    by_disc = _by([r for r in runs if r.summary.get("evaluation")], lambda r: r.discretiser)
    for d, group in sorted(by_disc.items()):
        records = [x for r in group for x in r.summary["evaluation"]["records"]]
        teachers = set(group[0].summary["config"]["trainer"]["teacher_boats"])
        robots = [x for x in records if x["boat"] not in teachers]
        teacher = [x for x in records if x["boat"] in teachers]
        if robots:
            wins = sum(x["success"] for x in robots)
            cells = [f"**all {d} runs**", f"{len(robots)} robot rounds", f"{wins / len(robots):.1%} ({wins})",
                     *([_in_a_row_rate(_pooled_in_a_row(records, teachers))] if in_a_row else []),
                     f"{sum(x['completed'] for x in robots) / len(robots):.1%}", "-",
                     f"{sum(x['success'] for x in teacher) / max(1, len(teacher)):.0%}", "-"]
            lines.append("| " + " | ".join(cells) + " |")
    return lines if len(lines) > 2 else ["No run was evaluated (sail-experiment --evaluate K)."]


def run_table(runs: list[Run]) -> list[str]:
    lines = ["| run | steps | slope | intercept | r | robots' rounds | robots' contacts | teacher rounds | "
             "teacher steps per round | wall time (s) | boat-steps/s |", "|" + " --- |" * 11]
    for r in runs:
        s = r.summary
        reg = s.get("regression") or {}
        teachers = set(s["config"]["trainer"]["teacher_boats"])
        robots = [b for b in s["per_boat"] if b not in teachers]
        tr = s["teacher_round_steps"]
        teacher_rounds = sum(s["per_boat"][b]["rounds"] for b in teachers)
        lines.append(
            f"| {r.name} | {s['steps']:,} | {_fmt(reg.get('slope'))} | {_fmt(reg.get('intercept'), ',.0f')} | "
            f"{_fmt(reg.get('rvalue'), '.3f')} | {sum(s['per_boat'][b]['rounds'] for b in robots)} | "
            f"{sum(s['per_boat'][b]['boundary_contacts'] for b in robots)} | {teacher_rounds} | "
            f"{_fmt(tr['mean'], ',.0f')} +- {_fmt(tr['std'], ',.0f')} | {s['wall_time_s']:,.0f} | "
            f"{_fmt(s['boat_steps_per_s'], ',.0f')} |")
    return lines


def _rate(robots: dict | None) -> str:
    if not robots or robots.get("success_rate") is None:
        return "-"
    lo, hi = robots["success_interval"]
    return f"{robots['success_rate']:.0%} [{lo:.0%}, {hi:.0%}] ({robots['successes']}/{robots['rounds']})"


def _in_a_row_rate(figure: dict | None) -> str:
    """A clean rate of rounds sailed in a row (exp_evaluate's ``in_a_row``) with its 95 % Wilson interval and
    counts; '-' where there is none (a summary from before the figure existed)."""
    if not figure or figure.get("rate") is None:
        return "-"
    lo, hi = figure["interval"]
    return f"{figure['rate']:.0%} [{lo:.0%}, {hi:.0%}] ({figure['clean']}/{figure['rounds']})"


def _pooled_in_a_row(records: list[dict], teachers: set) -> dict | None:
    """The robots' rounds in a row of ``records`` pooled: clean, rounds, rate and Wilson interval (None when no
    record has them)."""
    from sail_bringup.exp_evaluate import wilson_interval

    sequences = [x["in_a_row"] for x in records if x["boat"] not in teachers and "in_a_row" in x]
    if not sequences:
        return None
    clean, n = sum(s["clean"] for s in sequences), sum(s["rounds"] for s in sequences)
    return {"clean": clean, "rounds": n, "rate": clean / n, "interval": wilson_interval(clean, n)}


def _pooled(records: list[dict], teachers: set) -> dict:
    from sail_bringup.exp_evaluate import wilson_interval

    robots = [x for x in records if x["boat"] not in teachers]
    wins = sum(x["success"] for x in robots)
    return {"success_rate": wins / len(robots) if robots else None, "successes": wins, "rounds": len(robots),
            "success_interval": wilson_interval(wins, len(robots))}


def learner_table(runs: list[Run]) -> list[str]:
    """Per learner variant and seed: clean first rounds (95 % Wilson interval), with the clean rounds in a row
    when a summary has them, frames vs the teacher, held-out rates, wall time; then each variant's rounds pooled
    over its seeds."""
    in_a_row = any("in_a_row" in (r.summary.get("evaluation") or {}).get("robots", {}) for r in runs)
    extra = " clean rounds in a row, training course |" if in_a_row else ""
    lines = [f"| learner | seed | clean rounds, training course |{extra} frames per round / teacher's | "
             "contacts per 10,000 frames | wind shifts and gusts | held-out course | wall time (s) |",
             "|" + " --- |" * (9 if in_a_row else 8)]
    pooled: dict[str, dict[str, list]] = {}
    for r in sorted(runs, key=lambda r: (list(LEARNER_ORDER).index(r.label) if r.label in LEARNER_ORDER else 99,
                                         r.label, r.seed)):
        ev = r.summary.get("evaluation") or {}
        held = ev.get("held_out") or {}
        robots = ev.get("robots")
        ratio = robots.get("steps_ratio_to_teacher") if robots else None
        contacts = robots.get("contacts_per_10k_frames") if robots else None
        row = f" {_in_a_row_rate((robots or {}).get('in_a_row'))} |" if in_a_row else ""
        lines.append(f"| {r.label} | {r.seed} | {_rate(robots)} |{row} {_fmt(ratio, '.2f')} | "
                     f"{_fmt(contacts, '.1f')} | {_rate((held.get('wind') or {}).get('robots'))} | "
                     f"{_rate((held.get('course') or {}).get('robots'))} | {r.summary['wall_time_s']:,.0f} |")
        teachers = set(r.summary["config"]["trainer"]["teacher_boats"])
        mine = pooled.setdefault(r.label, {"training": [], "wind": [], "course": [], "teachers": teachers})
        mine["training"] += ev.get("records", [])
        for name in ("wind", "course"):
            mine[name] += (held.get(name) or {}).get("records", [])
    for label, p in pooled.items():
        t = p["teachers"]
        row = f" {_in_a_row_rate(_pooled_in_a_row(p['training'], t))} |" if in_a_row else ""
        lines.append(f"| **{label}, all seeds** | | {_rate(_pooled(p['training'], t))} |{row} | | "
                     f"{_rate(_pooled(p['wind'], t))} | {_rate(_pooled(p['course'], t))} | |")
    return lines


def fig_learning_curve(runs: list[Run], out: Path) -> Path:
    """Greedy clean-round rate of each learner variant during training (mean over seeds, seeds as dots)."""
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    for label, group in _by(runs, lambda r: r.label).items():
        curves = [r.summary.get("learning_curve") or [] for r in group]
        steps = sorted({p["step"] for c in curves for p in c})
        if not steps:
            continue
        means = [np.mean([p["success_rate"] for c in curves for p in c if p["step"] == s]) for s in steps]
        line, = ax.plot(steps, means, marker="o", label=label)
        for c in curves:
            ax.scatter([p["step"] for p in c], [p["success_rate"] for p in c], s=8, color=line.get_color(),
                       alpha=0.4)
    ax.set_xlabel("training frames")
    ax.set_ylabel("greedy clean-round rate")
    ax.set_ylim(-0.02, 1.02)
    ax.axhline(0.9, color="grey", lw=0.8, ls="--")
    ax.legend(fontsize=8)
    ax.set_title("Learning curves (greedy evaluation of a copy that does not learn)")
    return _save(fig, out / "learning_curve.png")


def write_learner_report(runs: list[Run], root: Path, out: Path) -> list[str]:
    """The learners section of report.md (and its figure)."""
    path = fig_learning_curve(runs, out)
    return ["## Learners (sail-experiment --grid learners)", "",
            "Clean round: a round completed without touching the boundary, greedy, from varied starts; "
            "95 % Wilson intervals; frames per round against the scripted teacher's from the same starts.", "",
            *learner_table(runs), "", "### Learning curves", "", f"![learning curves]({path.name})", ""]


def _learner_sections(runs: list[Run], root: Path, out: Path) -> tuple[list[str], list[Run]]:
    """The report's head with the learners' and the lakes' sections, and the runs of the paper's grid left."""
    lake_runs = [r for r in runs if lake_seed(r) is not None or trained_on_lakes(r)]
    learner_runs = [r for r in runs if r.label and r not in lake_runs]
    paper_runs = [r for r in runs if not r.label and r not in lake_runs]
    head = [f"# Headless experiment report: {len(runs)} runs under `{root}`", ""]
    if learner_runs:
        head += write_learner_report(learner_runs, root, out)
    if lake_runs:
        head += write_lakes_report(lake_runs, out)
    return head, paper_runs


def write_report(root: str | Path, out: str | Path | None = None) -> Path:
    """Every figure and report.md for the runs under ``root`` (into ``out``, default ``root``)."""
    root = Path(root)
    out = Path(out) if out else root
    out.mkdir(parents=True, exist_ok=True)
    runs = load_runs(root)
    if not runs:
        raise FileNotFoundError(f"no finished runs (summary.json) under {root}")
    head, runs = _learner_sections(runs, root, out)
    if not runs:
        report = out / "report.md"
        report.write_text("\n".join(head) + "\n")
        return report
    lines = head
    figures = []
    for d, group in sorted(_by(runs, lambda r: r.discretiser).items()):
        figures.append((f"Fig. 5 ({d})", fig_summed_reward(group, d, out)))
    figures.append(("Fig. 6", fig_slope_vs_m(runs, out)))
    s_star_lines = ["| discretiser | s* run | s* | H(s*) (bits) | S* run | size of S* | S* states with H > H(s*) |",
                    "|" + " --- |" * 7]
    examples = []
    for d, group in sorted(_by(runs, lambda r: r.discretiser).items()):
        pairs = s_star_pairs(group)
        figures.append((f"Fig. 7 ({d})", fig_entropy(pairs, d, out)))
        for p in pairs:
            res = p["result"]
            above = int(np.sum(res.member_entropy_bits > res.s_star_entropy_bits))
            s_star_lines.append(f"| {d} | {p['small'].name} | {res.s_star} | {res.s_star_entropy_bits:.3f} | "
                                f"{p['large'].name} | {len(res.members)} | {above} |")
        example = pick_example_run(group)
        path, info = fig_nearness(example, d, out)
        examples.append((d, info))
        figures.append((f"Fig. 9 ({d})", path))
        figures.append((f"Fig. 1 ({d})", fig_scene(example, d, out)))
    lines += ["## Slope and intercept of the summed reward against step, beside the paper's", "",
              "Mean +- sd over seeds; the summed reward is that of all three boats per "
              f"{runs[0].summary['summed_reward']['every_steps']:,} steps.", "", *slope_table(runs), "",
              "## Greedy evaluation (no updates, varied starts)", "",
              "Success: a round completed without touching the boundary. The paper: no robot round without "
              "a boundary contact.", "", *evaluation_table(runs), "",
              "## Action-selection entropy: s* and S* (paper section 6)", "",
              f"The paper: H(s*) = {PAPER_H_S_STAR[0]} and {PAPER_H_S_STAR[1]}; most of S*_500 had higher entropy.",
              "", *s_star_lines, ""]
    for d, info in examples:
        q = ", ".join(f"{v:.1f}" for v in info["q"])
        lines.append(f"Example state ({d}): state {info['state']} of {info['run']}, Q = {q} (left, straight, "
                     f"right), H = {info['entropy_bits']:.3f} bits (paper: state 39 of m = 100, "
                     "Q = -711.9, -717.9, -720.0).")
    lines += ["", "## Runs", "", *run_table(runs), "", "## Figures", ""]
    for title, path in figures:
        lines += [f"### {title}", "", f"![{title}]({path.name})", ""]
    report = out / "report.md"
    report.write_text("\n".join(lines) + "\n")
    return report


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="sail-report", description=__doc__.splitlines()[0])
    parser.add_argument("dir", help="folder holding the runs (searched recursively for summary.json)")
    parser.add_argument("--out", default=None, help="where to write the figures and report.md (default: DIR)")
    args = parser.parse_args(argv)
    try:
        report = write_report(args.dir, args.out)
    except FileNotFoundError as exc:
        print(f"sail-report: error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {report} and its figures")
    return 0


if __name__ == "__main__":
    sys.exit(main())
