"""PNG plots of a scenario run, like the thesis figures."""
from __future__ import annotations

import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from sitl.scenarios.metrics import EUL, P, PHI, PSI, THR, V, W, point_to_polyline  # noqa: E402
from sitl.scenarios.recorder import FlightRecorder  # noqa: E402


def _faultlines(ax, faults):
    for f in faults:
        ax.axvline(f.t_s, color="r", lw=0.8, ls="--", alpha=0.6)


def render(rec: FlightRecorder, t0_s: float, path_N: np.ndarray, faults, out_dir: str,
           title: str) -> list[str]:
    t_abs, X = rec.truth.arrays()
    if X.size == 0:
        return []
    t = t_abs - t0_s
    files = []

    def save(fig, name):
        p = os.path.join(out_dir, name)
        fig.suptitle(title)
        fig.tight_layout()
        fig.savefig(p, dpi=90)
        plt.close(fig)
        files.append(p)

    # 3-D path against the reference (NED shown as north, east, up).
    fig = plt.figure(figsize=(6, 5))
    ax = fig.add_subplot(projection="3d")
    ax.plot(X[:, 0], X[:, 1], -X[:, 2], label="flown")
    ax.plot(path_N[:, 0], path_N[:, 1], -path_N[:, 2], "k--", label="reference")
    ax.set_xlabel("north m"), ax.set_ylabel("east m"), ax.set_zlabel("up m")
    ax.legend()
    save(fig, "path3d.png")

    panels = [("position m", X[:, P], ["x N", "y E", "z D"]),
              ("Euler deg", np.degrees(X[:, EUL]), ["roll", "pitch", "yaw"]),
              ("body rates deg/s", np.degrees(X[:, W]), ["p", "q", "r"]),
              ("rotor thrust N", X[:, THR], ["T1", "T2", "T3", "T4"]),
              ("sagittal phi deg", np.degrees(X[:, PHI]), ["1", "2", "3", "4"]),
              ("frontal psi deg", np.degrees(X[:, PSI]), ["1", "2", "3", "4"])]
    fig, axes = plt.subplots(len(panels), 1, figsize=(8, 12), sharex=True)
    for ax, (label, y, names) in zip(axes, panels):
        for k in range(y.shape[1]):
            ax.plot(t, y[:, k], lw=1, label=names[k])
        ax.set_ylabel(label)
        ax.legend(loc="upper right", fontsize=7, ncol=4)
        _faultlines(ax, faults)
    axes[-1].set_xlabel("scenario time s")
    save(fig, "states.png")

    err = np.array([point_to_polyline(p, path_N) for p in X[:, P]])
    fig, axes = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    axes[0].plot(t, err)
    axes[0].set_ylabel("tracking error m")
    axes[1].plot(t, np.linalg.norm(X[:, V], axis=1))
    axes[1].set_ylabel("speed m/s")
    axes[1].set_xlabel("scenario time s")
    for ax in axes:
        _faultlines(ax, faults)
    save(fig, "tracking.png")
    return files


def turn_overlay(runs: list[tuple[str, np.ndarray, np.ndarray, float, np.ndarray]], out_path: str) -> str:
    """One figure with every turn (name, truth times, truth states, t0, path): path, speed,
    yaw rate and cross-track error."""
    fig, axes = plt.subplots(2, 2, figsize=(11, 8))
    for name, t_abs, X, t0, path in runs:
        if X.size == 0:
            continue
        t = t_abs - t0
        axes[0, 0].plot(X[:, 1], X[:, 0], label=name)
        axes[0, 0].plot(path[:, 1], path[:, 0], "k--", lw=0.6)
        axes[0, 1].plot(t, np.linalg.norm(X[:, V], axis=1), label=name)
        axes[1, 0].plot(t, np.degrees(X[:, 11]), label=name)
        axes[1, 1].plot(t, [point_to_polyline(p, path) for p in X[:, P]], label=name)
    axes[0, 0].set_xlabel("east m"), axes[0, 0].set_ylabel("north m"), axes[0, 0].axis("equal")
    axes[0, 1].set_ylabel("speed m/s")
    axes[1, 0].set_ylabel("yaw rate deg/s")
    axes[1, 1].set_ylabel("cross-track error m")
    for ax in axes.flat:
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out_path, dpi=90)
    plt.close(fig)
    return out_path
