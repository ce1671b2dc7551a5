"""Markdown tables from phomo-study output directories, side by side with the thesis.

    python3 tools/study_table.py out/study/thesis-4dof-texture [more study dirs...]

For each DIR (holding summary.json), prints one table: a row per method with the rate per
depth (the thesis's experiment sets 1-3) and overall, the pose error of the converged runs,
the median iterations, the runs passing the thesis's literal test (best ||s - s*|| below the
spec's error and final SSD below 1), the failures by kind (from starts.csv) and, where the
thesis has the figure, its rate (Tables 4.1 and 4.2, by study name: 'blocks' or 'texture'
in the spec's file name, 4 DOF only). Failure kinds:
  ssd      the pose within the criteria, the final SSD not (a near miss)
  wrong    the features (nearly) regulated, best ||s - s*|| < 2e-3, at a pose 1 cm or more
           away: an equilibrium that is not the desired one (the thesis's failure mode)
  lost     otherwise, the camera left the target (final SSD above 98 % of the desired
           image's mean square: a black view) or the image gave no features
  other    neither: not settled within the iterations
Standard library only, so it runs with any python3.
"""
import csv
import json
import sys
from pathlib import Path

# Thesis Tables 4.1 (synthetic blocks) and 4.2 (dense texture): per set (depth 1.8, 1.9,
# 2.0 m) and average, in percent. Its weighted moments use the custom exponential
# w = K exp(-a (x^2 + y^2)^2) (4.26), our "quartic"; it has no Gaussian-weighted column.
THESIS = {
    "blocks": {"plain_moments": [0, 0, 0, 0], "luminance": [85.1, 85.1, 85.1, 85.1],
               "weighted": [96.29, 93.82, 92.59, 94.23]},
    "texture": {"plain_moments": [51.85, 55.55, 60.49, 55.96], "luminance": [0, 0, 0, 0],
                "weighted": [100, 100, 96.29, 98.76]},
}


def thesis_key(m):
    """The thesis column of a method of summary.json (by its kind and weight)."""
    if m.get("kind") == "luminance":
        return "luminance"
    if m.get("kind") == "moments" and m.get("lhat", "desired") == "desired":
        if m.get("weight") == "none":
            return "plain_moments"
        if m.get("weight") == "quartic" and m.get("border") == 0.01:  # the protocol's weight
            return "weighted"
    return None


def pct(x):
    return f"{100.0 * x:.1f} %"


def fmt_m(x):
    if x is None or x != x:
        return "-"
    return f"{x * 1e3:.3f} mm" if x >= 1e-4 else f"{x * 1e6:.2f} um"


def failures(d, s):
    """Failure counts per method from starts.csv: {method: {kind: n}}."""
    c = s.get("criteria", {"ssd": 1.0, "pose_m": 1e-3, "pose_deg": 1.0})
    black = s.get("desired_mean_square", float("inf"))
    out = {}
    with open(Path(d) / "starts.csv") as f:
        for r in csv.DictReader(f):
            if r["converged"] == "1":
                continue
            ssd, te, re, be = (float(r[k]) for k in ("final_ssd", "final_translation_error_m",
                                                      "final_rotation_error_deg", "best_error"))
            if te < c["pose_m"] and re < c["pose_deg"]:
                kind = "ssd"
            elif be < 2e-3 and te >= 0.01:
                kind = "wrong"
            elif ssd > 0.98 * black or be != be:
                kind = "lost"
            else:
                kind = "other"
            k = out.setdefault(r["method"], {})
            k[kind] = k.get(kind, 0) + 1
    return out


def table(d):
    s = json.loads((Path(d) / "summary.json").read_text())
    fails = failures(d, s)
    spec = Path(s["spec"]).name
    ref = None
    if "4dof" in spec:
        ref = THESIS["blocks"] if "blocks" in spec else THESIS["texture"] if "texture" in spec else None
    methods = s["methods"]
    depths = [p["depth_m"] for p in next(iter(methods.values()))["per_depth"]]
    head = ["method"] + [f"{z:g} m" for z in depths] + ["all", "converged: translation median (max)",
                                                           "rotation max", "iterations run (median)",
                                                           "thesis test passed", "failures"]
    if ref:
        head.append("thesis (sets 1-3; average)")
    out = [f"`{spec}`, {s['starts']} starts:", "", "| " + " | ".join(head) + " |",
           "|" + "---|" * len(head)]
    for name, m in methods.items():
        row = [name] + [f"{p['converged']}/{p['total']}" for p in m["per_depth"]]
        row.append(f"**{pct(m['rate'])}** ({m['converged']}/{m['total']})")
        ct = m.get("converged_translation_error_m", {})
        cr = m.get("converged_rotation_error_deg", {})
        row.append(f"{fmt_m(ct.get('median'))} ({fmt_m(ct.get('max'))})" if m["converged"] else "-")
        row.append(f"{cr.get('max'):.3f} deg" if m["converged"] else "-")
        row.append(f"{m['median_iterations']:.0f}" if m["converged"] else "-")
        row.append(str(m.get("thesis_test_passed", "-")))
        f = fails.get(name, {})
        row.append(", ".join(f"{k} {f[k]}" for k in ("ssd", "wrong", "lost", "other") if k in f) or "-")
        if ref:
            r = ref.get(thesis_key(m))
            row.append("; ".join(f"{v:g}" for v in r[:3]) + f"; **{r[3]:g} %**" if r else "-")
        out.append("| " + " | ".join(row) + " |")
    if len(next(iter(methods.values())).get("per_tilt", [])) > 1:
        out += ["", "By the start's tilt about x and y:", ""] + tilt_table(methods)
    return "\n".join(out)


def tilt_class(t):
    axes = [abs(t["rx_deg"]), abs(t["ry_deg"])]
    n = sum(a > 0 for a in axes)
    return (n, max(axes))


def tilt_label(c):
    n, mag = c
    return "no tilt" if n == 0 else f"{'one axis' if n == 1 else 'both axes'} {mag:g} deg"


def tilt_table(methods):
    classes = sorted({tilt_class(t) for m in methods.values() for t in m["per_tilt"]})
    head = ["method"] + [tilt_label(c) for c in classes]
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for name, m in methods.items():
        row = [name]
        for c in classes:
            ok = sum(t["converged"] for t in m["per_tilt"] if tilt_class(t) == c)
            n = sum(t["total"] for t in m["per_tilt"] if tilt_class(t) == c)
            row.append(f"{ok}/{n} ({pct(ok / n) if n else '-'})")
        out.append("| " + " | ".join(row) + " |")
    return out


def main(argv):
    if len(argv) < 2:
        sys.exit(__doc__)
    for d in argv[1:]:
        try:
            print(table(d))
        except (OSError, KeyError, ValueError) as e:
            sys.exit(f"study_table: {d}: {e}")
        print()


if __name__ == "__main__":
    main(sys.argv)
