"""PNG figures of bench/dob_paper_sim.py, laid out like the paper's Fig. 6, 7 and 8."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

CHANNELS = ("z [m]", "roll [deg]", "pitch [deg]", "yaw [deg]")
U_LABELS = ("u1 [N]", "u2 [N m]", "u3 [N m]", "u4 [N m]")
D_LABELS = ("d1 [m/s^2]", "d2 [rad/s^2]", "d3 [rad/s^2]", "d4 [rad/s^2]")
STYLE = {"dob": dict(color="tab:blue", lw=1.2), "pid": dict(color="tab:orange", lw=1.0, ls="--")}


def _scale(i: int) -> float:
    return 1.0 if i == 0 else np.degrees(1.0)


def paper_figures(logs: dict, folder: Path) -> list[Path]:
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths = []

    fig, axes = plt.subplots(4, 1, figsize=(8, 9), sharex=True)
    for i, ax in enumerate(axes):
        any_log = next(iter(logs.values()))
        ax.plot(any_log.t, any_log.xi_sp[:, i] * _scale(i), color="k", lw=0.8, label="setpoint")
        for name, log in logs.items():
            ax.plot(log.t, log.xi[:, i] * _scale(i), label=name.upper(), **STYLE[name])
        ax.set_ylabel(CHANNELS[i])
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right")
    axes[-1].set_xlabel("t [s]")
    fig.suptitle("Fig. 6: altitude and attitude tracking (plant with model mismatch)")
    paths.append(_save(fig, folder / "fig6_tracking.png"))

    fig, axes = plt.subplots(4, 1, figsize=(8, 9), sharex=True)
    for i, ax in enumerate(axes):
        for name, log in logs.items():
            ax.plot(log.t, log.u[:, i], label=name.upper(), **STYLE[name])
        ax.set_ylabel(U_LABELS[i])
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right")
    axes[-1].set_xlabel("t [s]")
    fig.suptitle("Fig. 7: control inputs")
    paths.append(_save(fig, folder / "fig7_control.png"))

    log = logs["dob"]
    fig, axes = plt.subplots(4, 1, figsize=(8, 9), sharex=True)
    for i, ax in enumerate(axes):
        ax.plot(log.t, log.d_sin[:, i], color="k", lw=0.8, label="d (eq. 28, sinusoids)")
        ax.plot(log.t, log.d_hat[:, i], color="tab:blue", lw=1.0, label="d_hat (DOB)")
        ax.set_ylabel(D_LABELS[i])
        ax.grid(alpha=0.3)
        # The take-off transient (ground contact, eq. (29)'s setpoint step at
        # t = 5 s) reaches 100x the sinusoids; keep the axis on the sinusoids.
        span = 2.0 * np.max(np.abs(log.d_sin[:, i]))
        ax.set_ylim(-span, span)
    axes[0].legend(loc="upper right")
    axes[-1].set_xlabel("t [s]")
    fig.suptitle("Fig. 8: disturbance estimation (take-off transient clipped)")
    paths.append(_save(fig, folder / "fig8_disturbance.png"))
    return paths


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
