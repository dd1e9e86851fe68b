"""PNG plots of ``torquewatch explain``: the residual against velocity, position and
frequency per axis (the located region marked) and the fit before and after."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .plots import save_figure  # noqa: E402


def plot_explain(traces: dict, document: dict, out_dir: Path) -> tuple[Path, ...]:
    """Write one residual figure per axis and one fit figure; returns the paths."""
    model = traces["model"]
    names = model.spec.axis_names
    used = (model.blocks.label >= 0)[:, None] * model.blocks.weight
    f = model.f_out
    r0 = f - traces["nominal_pred"]
    r1 = f - traces["final_pred"]
    v = np.concatenate([rec.dq_out for rec in model.fit])
    q = np.concatenate([rec.q_out for rec in model.fit])
    t = np.concatenate([rec.t_out for rec in model.fit])
    dt_out = float(model.fit[0].t_out[1] - model.fit[0].t_out[0])
    paths = []
    for i, axis in enumerate(names):
        keep = used[:, i] > 0
        fig, ax = plt.subplots(1, 3, figsize=(13, 3.6))
        ax[0].plot(v[keep, i], r0[keep, i], ".", ms=1.5, label="nominal")
        ax[0].plot(v[keep, i], r1[keep, i], ".", ms=1.5, label="with findings")
        ax[0].set_xlabel(f"v_{axis} [m/s]")
        ax[0].set_ylabel("residual force [N]")
        ax[1].plot(q[keep, i], r0[keep, i], ".", ms=1.5)
        ax[1].plot(q[keep, i], r1[keep, i], ".", ms=1.5)
        ax[1].set_xlabel(f"q_{axis} [m]")
        loc = document["location"].get(axis, {})
        if "position" in loc:
            lo, hi = loc["position"]["interval"]
            ax[1].axvspan(lo, hi, color="orange", alpha=0.2, label="located interval")
            ax[1].legend(fontsize=7)
        for finding in document["findings"]:
            if finding["axis"] == axis and "interval" in finding["where"]:
                lo, hi = finding["where"]["interval"]
                ax[1].axvspan(lo, hi, color="red", alpha=0.2)
        spec0 = np.abs(np.fft.rfft(r0[:, i] - r0[:, i].mean())) ** 2
        spec1 = np.abs(np.fft.rfft(r1[:, i] - r1[:, i].mean())) ** 2
        freq = np.fft.rfftfreq(r0.shape[0], dt_out)
        ax[2].semilogy(freq[1:], spec0[1:], lw=0.7)
        ax[2].semilogy(freq[1:], spec1[1:], lw=0.7)
        ax[2].set_xlabel("frequency [Hz]")
        ax[0].legend(fontsize=7, markerscale=5)
        fig.suptitle(f"axis {axis}: residual of the nominal model and with the findings")
        paths.append(save_figure(fig, out_dir / f"explain_residual_{axis}.png"))
    fig, ax = plt.subplots(len(names), 1, figsize=(10, 2.6 * len(names)), squeeze=False)
    for i, axis in enumerate(names):
        ax[i, 0].plot(t, f[:, i], lw=0.8, label="measured (filtered)")
        ax[i, 0].plot(t, traces["nominal_pred"][:, i], lw=0.6, label="nominal")
        ax[i, 0].plot(t, traces["final_pred"][:, i], lw=0.6, label="with findings")
        ax[i, 0].set_ylabel(f"f_{axis} [N]")
    ax[-1, 0].set_xlabel("t [s]")
    ax[0, 0].legend(fontsize=7)
    paths.append(save_figure(fig, out_dir / "explain_fit.png"))
    return tuple(paths)
