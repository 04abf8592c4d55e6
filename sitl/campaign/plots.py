"""Campaign plots: success rate over fault time x lost fraction (or the first two numeric
swept parameters), and success per value of each categorical parameter."""
from __future__ import annotations

from pathlib import Path

import numpy as np


def _numeric(rows, key):
    vals = [r["overrides"].get(key) for r in rows]
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals) and len(set(vals)) > 1


def _edges(v: np.ndarray, max_bins: int = 8):
    u = np.unique(v)
    if len(u) <= max_bins:  # one cell per value
        mids = (u[1:] + u[:-1]) / 2 if len(u) > 1 else np.array([])
        span = (u[-1] - u[0]) or 1.0
        lo, hi = u[0] - span / (2 * max(1, len(u) - 1)), u[-1] + span / (2 * max(1, len(u) - 1))
        return np.concatenate([[lo], mids, [hi]])
    return np.linspace(v.min(), v.max() + 1e-12, max_bins + 1)


def plot_campaign(summary: dict, rows: list[dict], keys: list[str], out_dir: Path) -> list[str]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    written = []
    if not rows:
        return written
    numeric = [k for k in keys if _numeric(rows, k)]
    preferred = [k for k in ("fault.time_s", "fault.lost_fraction") if k in numeric]
    axes_keys = (preferred + [k for k in numeric if k not in preferred])[:2]
    passed = np.array([bool(r["passed"]) for r in rows])
    title = f"{summary['campaign']}: {summary['passed']}/{summary['runs_completed']} passed"

    fig, ax = plt.subplots(figsize=(7, 5))
    if len(axes_keys) == 2:
        kx, ky = axes_keys
        x = np.array([float(r["overrides"][kx]) for r in rows])
        y = np.array([float(r["overrides"][ky]) for r in rows])
        ex, ey = _edges(x), _edges(y)
        n, _, _ = np.histogram2d(x, y, bins=[ex, ey])
        p, _, _ = np.histogram2d(x[passed], y[passed], bins=[ex, ey])
        with np.errstate(invalid="ignore", divide="ignore"):
            rate = np.where(n > 0, p / n, np.nan)
        mesh = ax.pcolormesh(ex, ey, rate.T, cmap="RdYlGn", vmin=0, vmax=1, shading="flat")
        for i in range(len(ex) - 1):
            for j in range(len(ey) - 1):
                if n[i, j]:
                    ax.text((ex[i] + ex[i + 1]) / 2, (ey[j] + ey[j + 1]) / 2,
                            f"{rate[i, j]:.0%}\n{int(p[i, j])}/{int(n[i, j])}",
                            ha="center", va="center", fontsize=7)
        ax.scatter(x[~passed], y[~passed], marker="x", color="k", s=12, label="failed run")
        fig.colorbar(mesh, ax=ax, label="success rate")
        ax.set_xlabel(kx)
        ax.set_ylabel(ky)
        if (~passed).any():
            ax.legend(loc="upper right", fontsize=7)
    elif len(axes_keys) == 1:
        kx = axes_keys[0]
        x = np.array([float(r["overrides"][kx]) for r in rows])
        ex = _edges(x)
        n, _ = np.histogram(x, ex)
        p, _ = np.histogram(x[passed], ex)
        with np.errstate(invalid="ignore", divide="ignore"):
            ax.bar((ex[:-1] + ex[1:]) / 2, np.where(n > 0, p / n, 0), width=np.diff(ex) * 0.9, color="tab:green")
        ax.set_xlabel(kx)
        ax.set_ylabel("success rate")
        ax.set_ylim(0, 1.05)
    else:
        ax.bar(["all runs"], [summary["success_rate"] or 0], color="tab:green")
        ax.set_ylim(0, 1.05)
        ax.set_ylabel("success rate")
    ax.set_title(title)
    fig.tight_layout()
    path = out_dir / "success_map.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    written.append(str(path))

    groups = summary.get("by", {})
    if groups:
        fig, axs = plt.subplots(1, len(groups), figsize=(3.2 * len(groups), 3.2), squeeze=False)
        for ax, (key, g) in zip(axs[0], groups.items()):
            labels = list(g)
            ax.bar(labels, [g[k]["success_rate"] for k in labels], color="tab:blue")
            ax.set_ylim(0, 1.05)
            ax.set_title(key, fontsize=9)
            ax.tick_params(axis="x", labelsize=7, rotation=30)
        axs[0][0].set_ylabel("success rate")
        fig.tight_layout()
        path = out_dir / "success_by_parameter.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(str(path))
    return written
