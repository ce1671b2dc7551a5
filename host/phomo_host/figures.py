"""The figures of the C++ tools, drawn from the data they write: `phomo-plot tune DIR`
(phomo-tune's CSV and tune.json) and `phomo-plot study DIR...` (phomo-study's starts.csv,
grid.csv and summary.json). Every figure is written aside and renamed."""
import csv
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402



def save(fig, path, tight=True):
    """Tight layout, written aside and renamed (a killed run never leaves a half PNG)."""
    path = Path(path)
    if tight:
        fig.tight_layout()
    tmp = path.with_name(f".{path.stem}.part{path.suffix}")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    tmp.replace(path)
    return path.name


def _curve(path):
    rows = list(csv.reader(open(path)))
    a = np.array([[float(x) for x in r] for r in rows[1:]])
    return a[:, 0], a[:, 1]


def tune(d):
    """responsiveness.png, orthogonality.png, conditioning.png in phomo-tune's directory."""
    d = Path(d)
    t = json.loads((d / "tune.json").read_text())
    c = t["criteria"]
    rs = f"rs{t['rs']}"
    out = []
    x, y = _curve(d / "responsiveness.csv")
    fig, ax = plt.subplots(figsize=(8, 4.2))
    ax.plot(x, y, color="tab:orange", label=f"||(L_wx, L_wy)|| of {rs} at P1")
    for m in c["responsiveness"]["maxima_deg"]:
        ax.axvline(m, color="0.4", ls="--", lw=0.8)
    ax.plot([], [], color="0.4", ls="--", lw=0.8, label="maxima: " + ", ".join(f"{m:g}" for m in c["responsiveness"]["maxima_deg"]) + " deg")
    ax.set(title=f"Responsiveness of {rs} to wx, wy against D1 (thesis 2.123)", xlabel="D1 (deg)",
           ylabel="||(L_wx, L_wy)||", xlim=(0, 360))
    ax.set_xticks(range(0, 361, 45))
    ax.legend(loc="best", fontsize=8)
    ax.grid(alpha=0.3)
    out.append(save(fig, d / "responsiveness.png"))

    x, y = _curve(d / "orthogonality.csv")
    fig, ax = plt.subplots(figsize=(8, 4.2))
    ax.plot(x, y, color="tab:green", label="L_p1 . L_p2 / ||L_p2|| (wx, wy parts)")
    ax.axhline(0, color="k", lw=0.6)
    for z in c["orthogonality"]["zeros_deg"]:
        ax.axvline(z, color="0.4", ls="--", lw=0.8)
    ax.plot([], [], color="0.4", ls="--", lw=0.8, label="zeros: " + ", ".join(f"{z:g}" for z in c["orthogonality"]["zeros_deg"]) + " deg")
    ax.set(title=f"Orthogonality of the P1 and P2 rows, D1 = {c['orthogonality']['d1_deg']:g} deg (thesis 2.127)",
           xlabel="D2 (deg)", ylabel="projection (feature units / rad)", xlim=(0, 360))
    ax.set_xticks(range(0, 361, 45))
    ax.legend(loc="best", fontsize=8)
    ax.grid(alpha=0.3)
    out.append(save(fig, d / "orthogonality.png"))

    rows = [r for r in csv.reader(open(d / "conditioning.csv")) if r and not r[0].startswith("#")]
    J = np.array([[float(v) for v in r] for r in rows])  # rows d1, columns d2
    step = t["step_deg"]
    fig, ax = plt.subplots(figsize=(7.5, 6))
    im = ax.imshow(J.T, origin="lower", extent=(0, 360, 0, 360), aspect="equal", cmap="viridis")
    cb = fig.colorbar(im, ax=ax, fraction=0.046, pad=0.04)
    cb.set_label("1 / cond(L_s)")
    marks = [(c["conditioning"]["d1_deg"], c["conditioning"]["d2_deg"], "o", "tab:red", "best 1/cond"),
             (0.0, 90.0, "s", "tab:cyan", "default"),
             (c["responsiveness"]["d1_deg"], c["orthogonality"]["d2_deg"], "^", "tab:pink", "2.123 then 2.127")]
    for x0, y0, mk, col, label in marks:
        ax.plot(x0 + step / 2, y0 + step / 2, mk, ms=10, mfc="none", mec=col, mew=2.5,
                label=f"{label}: ({x0:g}, {y0:g}) deg", clip_on=False)
    ax.set(title=f"1 / cond(L_s) over the shift angles, {rs} (thesis 2.128)", xlabel="D1 (deg)", ylabel="D2 (deg)")
    ax.set_xticks(range(0, 361, 90))
    ax.set_yticks(range(0, 361, 90))
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=1, fontsize=8, frameon=False)
    out.append(save(fig, d / "conditioning.png"))
    return out


def study(d):
    """map_<method>.png for every method with rows in a phomo-study directory."""
    d = Path(d)
    summary = json.loads((d / "summary.json").read_text())
    grid = {int(r["start"]): r for r in csv.DictReader(open(d / "grid.csv"))}
    rows = list(csv.DictReader(open(d / "starts.csv")))
    g = summary.get("grid", {})
    lateral, depths = int(g.get("lateral", 1)), g.get("depths_m", [0.0])
    signs, half = bool(g.get("signs", False)), g.get("half_extent_m", 0.0)
    out = []
    for name, m in summary.get("methods", {}).items():
        mine = [r for r in rows if r["method"] == name and int(r["start"]) in grid]
        n = len(depths)
        fig, axes = plt.subplots(1, n, figsize=(max(4.5, 3.6 * n + 1), 4.6), squeeze=False)
        for k, ax in enumerate(axes[0]):
            M = np.full((lateral, lateral), np.nan)
            tilt = []
            for r in mine:
                gr = grid[int(r["start"])]
                if int(gr["depth_index"]) != k:
                    continue
                gx, gy = int(gr["gx"]), int(gr["gy"])
                M[gy, gx] = float(r["converged"])
                rx, ry = float(gr["rx_deg"]), float(gr["ry_deg"])
                if rx or ry:
                    tilt.append((gx, gy, ry, rx))
            ax.imshow(M, cmap=matplotlib.colors.ListedColormap(["#d23232", "#3caa3c"]), vmin=0, vmax=1,
                      origin="upper", interpolation="nearest")
            for gx, gy, ry, rx in tilt:  # a tick toward the tilt (ry right, rx down)
                s = 0.4 / max(1.0, np.hypot(rx, ry))
                ax.plot([gx, gx + ry * s], [gy, gy + rx * s], color="w", lw=1.5)
            ax.set_xticks(range(lateral))
            ax.set_yticks(range(lateral))
            ax.tick_params(labelsize=7)
            ax.set_title(f"depth {depths[k]:.2f} m", fontsize=9)
            if signs:
                ax.set(xlabel="start column: signs of tx ty tz", ylabel="row: signs of rx ry rz")
            else:
                ax.set(xlabel=f"x (right), {lateral} cells over +-{half:.2f} m", ylabel="y (down)")
        legend = [Patch(color="#3caa3c", label="converged"), Patch(color="#d23232", label="not converged")]
        fig.legend(handles=legend, loc="lower center", ncol=2, fontsize=8, frameon=False)
        fig.suptitle(f"{name}: {m['converged']}/{m['total']} converged ({100 * m['rate']:.1f} %)"
                     + ("; white ticks: the start's tilt" if len(g.get("tilts_deg", [0])) > 1 else ""), fontsize=10)
        fig.tight_layout(rect=(0, 0.1, 1, 0.94))
        out.append(save(fig, d / f"map_{name}.png", tight=False))
    return out
