"""Plots. Each function takes ``ax=None`` and returns the axes (rliable's habit).

Array shapes are given in the docstrings; nothing here computes statistics beyond what
``clearance.stats`` provides.
"""

from __future__ import annotations

import io
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from clearance.stats import BetaPrior, PosteriorRule, approval_boundary  # noqa: E402

COLORS = plt.rcParams["axes.prop_cycle"].by_key()["color"]


def _ax(ax: Axes | None, figsize: tuple[float, float] = (6.4, 4.0)) -> Axes:
    if ax is None:
        _, ax = plt.subplots(figsize=figsize, constrained_layout=True)
    return ax


def approval_trajectories(trajectories: Mapping[str, tuple[Sequence[int], Sequence[float]]], rule: PosteriorRule,
                          ax: Axes | None = None, log: bool = False, stopping_time: int | None = None) -> Axes:
    """q_n against n for each controller (fig:posterior_evolution); n and q of equal length.

    ``stopping_time`` marks where the sequential rule stopped (a fixed campaign goes on to N_max)."""
    ax = _ax(ax)
    if stopping_time is not None:
        ax.axvline(stopping_time, color="black", ls="-.", lw=1, label=f"sequential stop N_π = {stopping_time}")
    for i, (name, (n, q)) in enumerate(trajectories.items()):
        ax.plot(n, q, lw=1.6, color=COLORS[i % len(COLORS)], label=name)
    taus = rule.q_thresholds()  # a boundary table decides on F, not on q: no q-level lines then
    if taus is not None:
        ax.axhline(taus[0], color="green", ls="--", lw=1, label=f"τ_A = {taus[0]:g}")
        ax.axhline(taus[1], color="red", ls="--", lw=1, label=f"τ_R = {taus[1]:g}")
    ax.axvline(rule.min_rollouts, color="gray", ls=":", lw=1, label=f"N_min = {rule.min_rollouts}")
    ax.set_xlim(1, rule.max_rollouts)
    ax.set_ylim(-0.02, 1.02)
    if log:
        ax.set_yscale("symlog", linthresh=1e-3)
        ax.set_ylim(0.0, 1.05)
    ax.set_xlabel("rollouts n")
    ax.set_ylabel(f"approval probability q_n = P(p ≥ {rule.p0:g} | D_n)")
    ax.legend(fontsize=7, ncol=2, loc="best")
    ax.grid(alpha=0.3)
    return ax


def posterior_density(alpha: float, beta: float, p0: float, ax: Axes | None = None,
                      prior: tuple[float, float] = (1.0, 1.0)) -> Axes:
    """Posterior Beta(α, β) density with p0 and the approval mass shaded (``stats.posterior``'s
    density and quantile: scipy.stats would cost a report command ~0.45 s of import)."""
    ax = _ax(ax)
    density = BetaPrior(alpha, beta).update(0, 0)
    lo = max(0.0, min(density.credible_interval(1.0 - 2e-4)[0], p0) - 0.05)  # its 10⁻⁴ quantile
    p = np.linspace(lo, 1.0, 600)
    d = density.pdf(p)
    ax.plot(p, d, color=COLORS[0], label=f"posterior Beta({alpha:g}, {beta:g})")
    ax.fill_between(p, d, where=p >= p0, color=COLORS[2], alpha=0.3, label="P(p ≥ p0)")
    ax.plot(p, BetaPrior(*prior).update(0, 0).pdf(p), color="gray", ls=":", label=f"prior Beta{prior}")
    ax.axvline(p0, color="black", ls="--", lw=1, label=f"p0 = {p0:g}")
    ax.set_xlabel("capability p")
    ax.set_ylabel("density")
    ax.legend(fontsize=8)
    return ax


def posteriors(posteriors: Mapping[str, tuple[float, float]], p0: float, ax: Axes | None = None) -> Axes:
    """Several Beta(α, β) posteriors on one axis with p0 (clearance compare)."""
    from scipy import stats

    lo = max(0.0, min(min(stats.beta.ppf(1e-3, a, b) for a, b in posteriors.values()), p0) - 0.03)
    p = np.linspace(lo, 1.0, 600)
    densities = {name: stats.beta.pdf(p, a, b) for name, (a, b) in posteriors.items()}
    return _curves(_ax(ax, figsize=(7.5, 4.2)), p, densities, p0, "capability p", "posterior density", 7)


def _curves(ax: Axes, x: np.ndarray, curves: Mapping[str, np.ndarray], p0: float, xlabel: str, ylabel: str,
            legend_size: int) -> Axes:
    """Curves over p in the palette's order, with the dashed p0 line."""
    for i, (name, y) in enumerate(curves.items()):
        ax.plot(x, y, color=COLORS[i % len(COLORS)], label=name)
    ax.axvline(p0, color="black", ls="--", lw=1, label=f"p0 = {p0:g}")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.legend(fontsize=legend_size)
    ax.grid(alpha=0.3)
    return ax


def approval_boundary_plot(rule: PosteriorRule, trials: int = 100, ax: Axes | None = None) -> Axes:
    """q against S at n = trials (fig:approval_boundary), with the empirical rule's threshold."""
    ax = _ax(ax)
    b = approval_boundary(rule, trials)
    s = b.successes
    ax.plot(s / trials, b.statistic, marker=".", color=COLORS[0], label="q = P(p ≥ p0 | S, N)")
    taus = rule.q_thresholds()
    if taus is not None:
        ax.axhline(taus[0], color="green", ls="--", lw=1, label=f"τ_A = {taus[0]:g}")
    if b.min_successes_to_approve is not None:
        ax.axvline(b.min_successes_to_approve / trials, color="green", ls=":",
                   label=f"minimal S to approve = {b.min_successes_to_approve}")
    ax.axvline(rule.p0, color="red", ls=":", label=f"empirical rule: p̂ ≥ {rule.p0:g}")
    ax.set_xlim(max(0.0, rule.p0 - 0.15), 1.0)
    ax.set_xlabel(f"empirical success p̂ = S / {trials}")
    ax.set_ylabel("approval probability q")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return ax


def reward_vs_safety(rewards: Mapping[str, Sequence[float]], safe: Mapping[str, Sequence[bool]],
                     ax: Axes | None = None) -> Axes:
    """Episode reward of safe and unsafe rollouts per controller (fig:reward_reliability)."""
    ax = _ax(ax, figsize=(7.5, 4.0))
    names = list(rewards)
    rng = np.random.default_rng(0)  # jitter only: a fixed generator, nothing statistical
    for i, name in enumerate(names):
        r = np.asarray(rewards[name], dtype=float)
        y = np.asarray(safe[name], dtype=bool)
        for flag, color, off in ((True, "tab:green", -0.15), (False, "tab:red", 0.15)):
            pts = r[y == flag]
            if pts.size:
                ax.scatter(i + off + rng.uniform(-0.07, 0.07, pts.size), pts, s=6, alpha=0.5, color=color,
                           label=("safe" if flag else "unsafe") if i == 0 else None)
    ax.set_xticks(range(len(names)), names, rotation=45, ha="right", fontsize=8)
    ax.set_ylabel("episode reward")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, axis="y")
    return ax


def training_progression(timesteps: Sequence[float], reward: Sequence[float], success: Sequence[float],
                         q: Sequence[float], ax: Axes | None = None) -> Axes:
    """Mean reward (right axis), empirical success and q_N (left axis) against timesteps."""
    ax = _ax(ax)
    t = np.asarray(timesteps, dtype=float) / 1e6
    ax.plot(t, success, marker="o", color=COLORS[0], label="empirical success p̂_N")
    ax.plot(t, q, marker="s", color=COLORS[2], label="approval probability q_N")
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("training timesteps (millions)")
    ax.set_ylabel("probability")
    ax2 = ax.twinx()
    ax2.plot(t, reward, marker="^", color=COLORS[3], ls="--", label="mean reward")
    ax2.set_ylabel("mean episode reward")
    lines = ax.get_legend_handles_labels()
    lines2 = ax2.get_legend_handles_labels()
    ax.legend(lines[0] + lines2[0], lines[1] + lines2[1], fontsize=8, loc="lower right")
    ax.grid(alpha=0.3)
    return ax


def capability_by_run(runs: Mapping[str, Sequence[tuple[float, float]]], p0: float, ax: Axes | None = None) -> Axes:
    """Capability (reference posterior mean) against training timesteps, one line per run."""
    ax = _ax(ax)
    for i, (run, points) in enumerate(runs.items()):
        t, c = zip(*sorted(points))
        ax.plot(np.asarray(t) / 1e6, c, marker="o", color=COLORS[i % len(COLORS)], label=run)
    ax.axhline(p0, color="black", ls="--", lw=1, label=f"p0 = {p0:g}")
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("training timesteps (millions)")
    ax.set_ylabel("capability (reference posterior mean)")
    ax.set_title("Training progression: reward zoo vs safety-aware training")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return ax


def oc_curves(p: np.ndarray, curves: Mapping[str, np.ndarray], p0: float, ax: Axes | None = None) -> Axes:
    """P(approve | p) for several rules; p shape (P,), each curve shape (P,)."""
    return _curves(_ax(ax), p, curves, p0, "true capability p", "P(approve | p)", 8)


def conditional_capability(panels: Mapping[str, Sequence[Mapping[str, float]]], p0: float, axes: Any = None) -> Any:
    """Posterior safe rate per bin of each operating parameter; rows have lo, hi, mean, ci_lo, ci_hi, n."""
    k = len(panels)
    if axes is None:
        fig, axes = plt.subplots(1, k, figsize=(3.0 * k, 3.2), constrained_layout=True, sharey=True)
        axes = np.atleast_1d(axes)
    for ax, (name, rows) in zip(axes, panels.items()):
        _binned(ax, rows, marker="o", capsize=3)
        ax.axhline(p0, color="black", ls="--", lw=1)
        ax.set_xlabel(name)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("posterior safe rate (95 % CI)")
    return axes


def _binned(ax: Axes, rows: Sequence[Mapping[str, float]], **style: Any) -> tuple[list[float], np.ndarray]:
    """The posterior mean per bin at the bin's centre, with its 95 % interval as error bars."""
    mids = [(r["lo"] + r["hi"]) / 2 for r in rows]
    mean = np.array([r["mean"] for r in rows])
    err = np.array([[r["mean"] - r["ci_lo"] for r in rows], [r["ci_hi"] - r["mean"] for r in rows]])
    ax.errorbar(mids, mean, yerr=err, **style)
    return mids, mean


def failure_panels(panels: Mapping[str, Sequence[Mapping[str, float]]], p0: float, columns: int = 4) -> Figure:
    """Small multiples: the posterior safe rate per bin of every varying parameter (shared y axis,
    the p0 line), each bin labelled with its failure count."""
    k = len(panels)
    rows = (k + columns - 1) // columns
    fig, axes = plt.subplots(rows, min(k, columns), figsize=(3.1 * min(k, columns), 2.6 * rows),
                             constrained_layout=True, sharey=True, squeeze=False)
    flat = axes.ravel()
    for ax, (name, bins) in zip(flat, panels.items()):
        mids, mean = _binned(ax, bins, marker="o", ms=4, capsize=3, lw=1.2)
        for x, m, r in zip(mids, mean, bins):
            if r.get("failures"):
                ax.annotate(f"{int(r['failures'])}✗", (x, m), textcoords="offset points", xytext=(0, -11),
                            ha="center", fontsize=7, color="#b3261e")
        ax.axhline(p0, color="black", ls="--", lw=1)
        ax.set_title(name, fontsize=9)
        ax.grid(alpha=0.3)
    for ax in flat[k:]:
        ax.set_visible(False)
    for ax in axes[:, 0]:
        ax.set_ylabel("posterior safe rate")
    fig.suptitle(f"Safe rate by operating condition (95 % credible intervals; dashed: p0 = {p0:g}; ✗ failures)",
                 fontsize=10)
    return fig


def failure_map_plot(m: Mapping[str, Any]) -> Figure:
    """Failure rate over a grid of two parameters, each cell labelled failures/n."""
    fig, ax = plt.subplots(figsize=(5.2, 4.0), constrained_layout=True)
    rate = np.array(m["rate"], dtype=float)
    mesh = ax.pcolormesh(m["x_edges"], m["y_edges"], np.ma.masked_invalid(rate), cmap="Reds", vmin=0,
                         vmax=max(0.05, float(np.nanmax(rate)) if np.isfinite(rate).any() else 1.0))
    fig.colorbar(mesh, ax=ax, label="failure rate")
    for i, row in enumerate(m["n"]):
        for j, n in enumerate(row):
            if n:
                x = (m["x_edges"][j] + m["x_edges"][j + 1]) / 2
                y = (m["y_edges"][i] + m["y_edges"][i + 1]) / 2
                ax.text(x, y, f"{m['failures'][i][j]}/{n}", ha="center", va="center", fontsize=7)
    ax.set_xlabel(m["x"])
    ax.set_ylabel(m["y"])
    ax.set_title("Where failures concentrate (failures / rollouts per cell)", fontsize=9)
    return fig


def predictive_bars(approve: float, reject: float, undecided: float, ax: Axes | None = None) -> Axes:
    ax = _ax(ax, figsize=(4.5, 2.6))
    ax.barh(["approve", "reject", "undecided"], [approve, reject, undecided],
            color=["tab:green", "tab:red", "tab:olive"])
    ax.set_xlim(0, 1)
    ax.set_xlabel("probability by N_max (posterior predictive)")
    return ax


def save(fig_or_ax: Any, path_stem: str | Path, formats: Sequence[str] = ("png", "svg")) -> list[Path]:
    fig = fig_or_ax.figure if hasattr(fig_or_ax, "figure") and not hasattr(fig_or_ax, "savefig") else fig_or_ax
    if isinstance(fig_or_ax, np.ndarray):
        fig = fig_or_ax.flat[0].figure
    out = []
    for ext in formats:
        p = Path(f"{path_stem}.{ext}")
        fig.savefig(p, dpi=130)
        # The first format's layout stands for the others: constrained layout measures every
        # label again on each draw, as much time as drawing the figure.
        fig.set_layout_engine("none")
        out.append(p)
    plt.close(fig)
    return out


def to_png_bytes(fig_or_ax: Any) -> bytes:
    fig = fig_or_ax.flat[0].figure if isinstance(fig_or_ax, np.ndarray) else getattr(fig_or_ax, "figure", fig_or_ax)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    return buf.getvalue()


def search_progress(rollouts: Sequence[int], failures: Sequence[int], plain_rate: float | None = None,
                    ax: Axes | None = None) -> Axes:
    """Failures found against rollouts spent by a search (both of one length); ``plain_rate``
    draws what plain sampling from G would find at that rate."""
    ax = _ax(ax, figsize=(6.4, 3.6))
    ax.plot(rollouts, failures, lw=1.8, color=COLORS[3], label="search")
    if plain_rate is not None:
        ax.plot(rollouts, [plain_rate * n for n in rollouts], lw=1, ls="--", color="gray",
                label=f"plain sampling at {1000 * plain_rate:.1f} per 1,000")
    ax.set_xlabel("rollouts spent")
    ax.set_ylabel("failures found")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return ax
