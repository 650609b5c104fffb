"""Figures of a sweep: per map and controller, heatmaps of the stability
class, of the passivity verdict and of the force error over the map's two
axes; and the delay study's maximum stable delay curves.

Cells are drawn on an index grid labelled with the values, so log-spaced
or uneven grids read evenly. Where other parameters (seeds, random keys)
vary within a cell, the cell shows the worst class, passive only if every
run was, and the median force error.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import BoundaryNorm, ListedColormap  # noqa: E402

from fluidamp.sweep.classify import _SEVERITY  # noqa: E402
from fluidamp.sweep.spec import SweepSpec  # noqa: E402

_CLASS_COLORS = ListedColormap(["#4caf50", "#ffb300", "#d32f2f"])  # stable, oscillating, unstable
_PASS_COLORS = ListedColormap(["#d32f2f", "#4caf50"])


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.3g}"
    return str(v)


def _cells(df, x: str, y: str | None):
    xs = sorted(df[x].unique())
    ys = sorted(df[y].unique()) if y else [None]
    cls = np.full((len(ys), len(xs)), np.nan)
    pas = np.full_like(cls, np.nan)
    err = np.full_like(cls, np.nan)
    for (i, yv) in enumerate(ys):
        dy = df if y is None else df[df[y] == yv]
        for j, xv in enumerate(xs):
            c = dy[dy[x] == xv]
            if not len(c):
                continue
            cls[i, j] = max(_SEVERITY[s] for s in c["stability"])
            pas[i, j] = float(c["passive"].astype(bool).all())
            err[i, j] = float(np.median(c["force_tracking_rms_ratio"]))
    return xs, ys, cls, pas, err


def plot_map(df, x: str, y: str | None, title: str, path: Path) -> None:
    """Three heatmaps (stability, passive, force error) of one map and controller."""
    xs, ys, cls, pas, err = _cells(df, x, y)
    fig, axs = plt.subplots(1, 3, figsize=(15, 1.6 + 0.35 * len(ys) + 1.2), constrained_layout=True)
    panels = [
        (cls, _CLASS_COLORS, BoundaryNorm([-0.5, 0.5, 1.5, 2.5], 3), "stability", ["stable", "oscillating", "unstable"]),
        (pas, _PASS_COLORS, BoundaryNorm([-0.5, 0.5, 1.5], 2), "passive (eq. 4)", ["no", "yes"]),
    ]
    for ax, (z, cmap, norm, name, labels) in zip(axs[:2], panels):
        im = ax.pcolormesh(z, cmap=cmap, norm=norm, edgecolors="w", linewidth=0.5)
        cb = fig.colorbar(im, ax=ax, ticks=range(len(labels)))
        cb.ax.set_yticklabels(labels)
        ax.set_title(name)
    with np.errstate(divide="ignore", invalid="ignore"):
        lz = np.log10(err)
    im = axs[2].pcolormesh(lz, cmap="viridis", vmin=np.nanmin(lz) if np.isfinite(lz).any() else -2, vmax=min(np.nanmax(lz), 1.0) if np.isfinite(lz).any() else 1, edgecolors="w", linewidth=0.5)
    fig.colorbar(im, ax=axs[2], label="log10 rms(F_a − ρF_h)/rms(ρF_h)")
    axs[2].set_title("force error")
    step = max(1, len(xs) // 12)
    for ax in axs:
        ax.set_xticks(np.arange(len(xs))[::step] + 0.5, [_fmt(v) for v in xs][::step], rotation=45, ha="right")
        ax.set_xlabel(x)
        if y:
            ax.set_yticks(np.arange(len(ys)) + 0.5, [_fmt(v) for v in ys])
            ax.set_ylabel(y)
        else:
            ax.set_yticks([])
    fig.suptitle(title)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_sweep_maps(spec: SweepSpec, df, out: Path) -> list[Path]:
    """Writes ``<map>_<controller>.png`` for every map and controller with rows."""
    paths = []
    for m in spec.maps:
        axes = list(m.axes)
        if not axes:
            continue
        x, y = axes[0], (axes[1] if len(axes) > 1 else None)
        for c in m.controllers:
            sub = df[(df["map"] == m.name) & (df["controller"] == c)]
            if not len(sub) or x not in sub:
                continue
            p = Path(out) / f"{m.name}_{c}.png"
            plot_map(sub, x, y, f"{spec.name} / {m.name}: {c} ({len(sub)} runs)", p)
            paths.append(p)
    return paths


def plot_delay_study(study: dict, path: Path) -> Path:
    """One panel per map: maximum stable (solid) and stable-and-passive
    (dashed) loop delay against the map's other axis, per controller."""
    curves = study["curves"]
    n = max(1, len(curves))
    fig, axs = plt.subplots(1, n, figsize=(5 * n, 4), constrained_layout=True, squeeze=False)
    for ax, (name, cur) in zip(axs[0], curves.items()):
        vals = cur["values"]
        xs = np.arange(len(vals))
        for c, style in ((study["passive_controller"], "C0"), (study["baseline_controller"], "C3")):
            if c not in cur:
                continue
            ms = [np.nan if v is None else v * 1e3 for v in cur[c]["max_stable_delay_s"]]
            mp = [np.nan if v is None else v * 1e3 for v in cur[c]["max_stable_passive_delay_s"]]
            ax.plot(xs, ms, "o-", color=style, label=f"{c}: stable")
            ax.plot(xs, mp, "s--", color=style, alpha=0.6, label=f"{c}: stable and passive")
        ax.set_xticks(xs, [_fmt(v) for v in vals] if cur["axis"] else [""])
        ax.set_xlabel(cur["axis"] or "")
        ax.set_ylabel("max stable loop delay [ms]")
        ax.set_title(name)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    r = study.get("delay_margin_ratio")
    fig.suptitle(f"delay margin ratio at the nominal point: {r:.3g}" if r is not None else f"delay margin ratio: n/a ({study.get('delay_margin_note', '')})")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
