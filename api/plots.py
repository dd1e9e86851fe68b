"""PNG figures (matplotlib, Agg backend: no screen needed)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .experiments import ExperimentResult  # noqa: E402


def save_figure(fig: plt.Figure, path: Path) -> Path:
    """Write `fig` as PNG to `path` via a temporary file (never a half-written PNG), close it."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp.png")
    fig.savefig(tmp, dpi=110, bbox_inches="tight")
    plt.close(fig)
    tmp.replace(path)
    return path


def plot_fig2(result: ExperimentResult, path: Path) -> Path:
    """Fig. 2: y tracking error with and without adaptation."""
    t, tr = result.traces["t"], result.traces
    fig, ax = plt.subplots(figsize=(8, 3.5))
    ax.plot(
        t,
        tr["e_without"] * 1e3,
        label=f"without adaptation (RMS {result.summary['rms_without'] * 1e3:.3g} mm)",
    )
    ax.plot(
        t,
        tr["e_with"] * 1e3,
        label=f"with adaptation (RMS {result.summary['rms_with'] * 1e3:.3g} mm)",
    )
    ax.set_xlabel("t [s]")
    ax.set_ylabel("y tracking error [mm]")
    ax.set_title("Fig. 2: circle tracking from 80 % of nominal parameters")
    ax.legend(loc="upper right", fontsize=8)
    ax.grid(alpha=0.3)
    return save_figure(fig, path)


def plot_fig3(result: ExperimentResult, path: Path) -> Path:
    """Fig. 3: estimates (relative to nominal) converging from zero, and the y error."""
    t = result.traces["t"]
    theta, nominal = result.traces["theta_hat"], result.traces["theta_nominal"]
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for i, label in enumerate(result.labels):
        ax1.plot(t, theta[:, i] / nominal[i], lw=0.8, label=label)
    ax1.axhline(1.0, color="k", lw=0.6, ls="--")
    ax1.set_ylim(-0.2, 2.0)
    ax1.set_ylabel("theta_hat / theta_nominal [-]")
    ax1.set_title("Fig. 3: estimates from zero on the realistic plant")
    ax1.legend(ncol=4, fontsize=6)
    ax1.grid(alpha=0.3)
    ax2.plot(t, result.traces["e_y"] * 1e3, lw=0.8)
    ax2.set_xlabel("t [s]")
    ax2.set_ylabel("y tracking error [mm]")
    ax2.grid(alpha=0.3)
    return save_figure(fig, path)


def plot_fig4(result: ExperimentResult, path: Path) -> Path:
    """Fig. 4: y tracking error and Coulomb estimate around the bearing failure."""
    t, tr, s = result.traces["t"], result.traces, result.summary
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True)
    ax1.plot(t, tr["e_y"] * 1e3, lw=0.8)
    ax1.axvline(s["t_fault"], color="r", lw=0.8, ls=":")
    ax1.set_ylabel("y tracking error [mm]")
    ax1.set_title(f"Fig. 4: y Coulomb friction x{s['factor']:g} at t = {s['t_fault']:g} s")
    ax1.grid(alpha=0.3)
    ax2.plot(t, tr["coulomb_hat"], label="estimate theta_f0")
    ax2.plot(t, tr["coulomb_true"], "k--", lw=0.8, label="true")
    ax2.fill_between(
        t,
        0.9 * tr["coulomb_true"],
        1.1 * tr["coulomb_true"],
        color="grey",
        alpha=0.2,
        label="true +/- 10 %",
    )
    ax2.set_xlabel("t [s]")
    ax2.set_ylabel("Coulomb friction y [N]")
    ax2.legend(fontsize=8)
    ax2.grid(alpha=0.3)
    return save_figure(fig, path)


def plot_traces(
    t: np.ndarray, series: dict[str, np.ndarray], path: Path, *, title: str, ylabel: str
) -> Path:
    """Generic time-series figure: one line per named series."""
    fig, ax = plt.subplots(figsize=(8, 3.5))
    for name, values in series.items():
        ax.plot(t, values, lw=0.8, label=name)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend(fontsize=7, ncol=2)
    ax.grid(alpha=0.3)
    return save_figure(fig, path)
