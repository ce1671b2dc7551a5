"""phomo-study on a tiny spec: summary, per-start rows, maps, resuming, re-judging stored
rows under a changed criterion, traces, tilted (6-DOF) starts and spec errors."""
import csv
import json
import os
import signal
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
BUILD = Path(os.environ.get("PHOMO_BUILD", ROOT / "build"))

SPEC = """scene: {scene}
desired: [0.0, 0.0, 1.8, 0.0, 0.0, 0.1745]
grid: {{depths: [1.9], half_extent: 0.1, lateral: 2, rotation_z_deg: 15{grid_extra}}}
control: {{iterations: 120{control_extra}}}
criteria: {{ssd: 1.0, pose_m: {pose_m}, pose_deg: 1.0}}
methods:
  - {{name: hybrid, kind: hybrid, weight: quartic, border: 0.01, features: 4dof, lhat: desired, gain: 2.0, luminance_gain: 1.0}}
  - {{name: plain, kind: moments, weight: none, features: 4dof, lhat: desired, gain: 2.0}}
"""


def study(*args):
    return subprocess.run([BUILD / "bin" / "phomo-study", *map(str, args)], capture_output=True, text=True, timeout=600)


def run(spec, out, *extra):
    res = study("--spec", spec, "--out", out, "--jobs", "2", *extra)
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout), res.stderr


# a loose settle speed: runs of this tiny study stop early once settled (the mechanics
# under test), well inside its 120 iterations
def write_spec(path, grid_extra="", pose_m=1e-3, control_extra=", settle_speed: 1.0e-2"):
    path.write_text(SPEC.format(scene=ROOT / "studies" / "painting.scene.yml", grid_extra=grid_extra, pose_m=pose_m,
                                control_extra=control_extra))
    return path


def test_tiny_study_and_resume(tmp_path):
    spec = write_spec(tmp_path / "tiny.yml")
    summary, _ = run(spec, tmp_path / "out")
    m = summary["methods"]
    assert summary["starts"] == 4 and m["hybrid"]["total"] == 4 and m["plain"]["total"] == 4
    # plain moments on a texture that overflows the view: the zero-border assumption fails
    assert m["hybrid"]["converged"] >= m["plain"]["converged"]
    assert m["hybrid"]["rate"] == m["hybrid"]["converged"] / 4
    rows = list(csv.DictReader(open(tmp_path / "out" / "starts.csv")))
    assert len(rows) == 8 and {r["method"] for r in rows} == {"hybrid", "plain"}
    # the maps: drawn by the host package from the data phomo-study wrote (grid.csv)
    plot = subprocess.run([ROOT / ".venv" / "bin" / "phomo-plot", "study", tmp_path / "out"], capture_output=True, text=True)
    assert plot.returncode == 0, plot.stderr
    assert sorted(json.loads(plot.stdout)[str(tmp_path / "out")]) == ["map_hybrid.png", "map_plain.png"]
    import matplotlib.image as mpimg
    assert mpimg.imread(tmp_path / "out" / "map_hybrid.png").shape[1] >= 400
    again, err = run(spec, tmp_path / "out")  # resumable: nothing left to run, same result
    assert "0 to run" in err
    assert again["methods"] == summary["methods"]
    assert m["hybrid"]["per_depth"][0]["total"] == 4
    # a stricter criterion re-judges the stored rows that ran every iteration, and runs again
    # those that stopped early once settled under the old criterion and now fail
    stored = list(csv.DictReader(open(tmp_path / "out" / "starts.csv")))
    early = [r for r in stored if int(r["stopped"]) >= 0]
    assert early and all(r["converged"] == "1" for r in early), "settled runs stop early, converged"
    assert all(int(r["stopped"]) < 119 for r in early)
    write_spec(spec, pose_m=1e-12)
    strict, err = run(spec, tmp_path / "out")
    assert f"{len(early)} to run" in err
    assert strict["methods"]["hybrid"]["converged"] == 0
    assert m["hybrid"]["converged"] > 0, "the tiny study must converge somewhere for this check to mean anything"


def test_stopping_once_settled_keeps_every_verdict(tmp_path):
    # the same starts with every iteration run (settle: 0) and with the early stop
    full, _ = run(write_spec(tmp_path / "full.yml", control_extra=", settle: 0, settle_speed: 1.0e-2"), tmp_path / "full")
    fast, _ = run(write_spec(tmp_path / "fast.yml"), tmp_path / "fast")
    rows = lambda d: {(r["start"], r["method"]): r for r in csv.DictReader(open(tmp_path / d / "starts.csv"))}
    a, b = rows("full"), rows("fast")
    assert a.keys() == b.keys()
    assert all(r["stopped"] == "-1" for r in a.values())
    assert any(r["stopped"] != "-1" for r in b.values())
    for k in a:
        assert a[k]["converged"] == b[k]["converged"], k
    assert full["criteria"]["settle"] == 0 and fast["criteria"]["settle"] == 20


def test_rows_do_not_depend_on_the_worker_count(tmp_path):
    spec = write_spec(tmp_path / "tiny.yml")
    a = study("--spec", spec, "--out", tmp_path / "one", "--jobs", 1)
    b = study("--spec", spec, "--out", tmp_path / "two", "--jobs", 2)
    assert a.returncode == 0 and b.returncode == 0, a.stderr + b.stderr
    assert (tmp_path / "one" / "starts.csv").read_bytes() == (tmp_path / "two" / "starts.csv").read_bytes()


def test_table_sets_the_study_beside_the_thesis(tmp_path):
    spec = write_spec(tmp_path / "mini-4dof-texture.yml")
    summary, _ = run(spec, tmp_path / "out")
    res = subprocess.run(["python3", ROOT / "tools" / "study_table.py", tmp_path / "out"], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    rows = {line.split("|")[1].strip(): line for line in res.stdout.splitlines() if line.startswith("| ") and "method" not in line}
    h = summary["methods"]["hybrid"]
    assert f"({h['converged']}/{h['total']})" in rows["hybrid"]
    assert "55.96 %" in rows["plain"]  # Table 4.2's plain-moment average beside ours
    failed = 4 - summary["methods"]["plain"]["converged"]
    head = [c.strip() for c in next(l for l in res.stdout.splitlines() if l.startswith("| method")).split("|")]
    kinds = rows["plain"].split("|")[head.index("failures")]
    assert failed == 0 or sum(int(w) for w in kinds.split() if w.isdigit()) == failed, kinds
    bad = subprocess.run(["python3", ROOT / "tools" / "study_table.py", tmp_path / "none"], capture_output=True, text=True)
    assert bad.returncode != 0 and "none" in bad.stderr


def test_trace_has_one_row_per_iteration(tmp_path):
    spec = write_spec(tmp_path / "tiny.yml")
    res = study("--spec", spec, "--out", tmp_path / "tr", "--trace", 1)
    assert res.returncode == 0, res.stderr
    rows = list(csv.DictReader(open(tmp_path / "tr" / "trace_1_plain.csv")))
    assert 1 <= len(rows) <= 120 and rows[0]["iteration"] == "0"
    for png in ("start", "desired", "plain_final", "hybrid_final"):
        assert (tmp_path / "tr" / f"trace_1_{png}.png").stat().st_size > 1000, png
    assert {"mode", "error", "translation_error_m", "vx", "wz", "e3"} <= set(rows[0])
    # 4-DOF laws never rotate about x or y
    assert all(float(r["wx"]) == 0.0 and float(r["wy"]) == 0.0 for r in rows)
    hybrid = list(csv.DictReader(open(tmp_path / "tr" / "trace_1_hybrid.csv")))
    assert all(float(r["wx"]) == 0.0 and float(r["wy"]) == 0.0 for r in hybrid)
    assert study("--spec", spec, "--out", tmp_path / "tr", "--trace", 4).returncode != 0  # starts are 0..3


def test_tilted_starts_rotate_the_optical_axis(tmp_path):
    spec = write_spec(tmp_path / "tilt.yml", grid_extra=", tilts_deg: [-10, 10]")
    res = study("--spec", spec, "--out", tmp_path / "tr", "--trace", 3)
    assert res.returncode == 0, res.stderr
    rows = list(csv.DictReader(open(tmp_path / "tr" / "trace_3_plain.csv")))
    # start 3 is cell (1, 1): tilted 10 deg about x and y on top of the 15 deg about z
    assert float(rows[0]["rotation_error_deg"]) > 16.0
    summary, _ = run(spec, tmp_path / "out")
    tilts = {(t["rx_deg"], t["ry_deg"]): t["total"] for t in summary["methods"]["plain"]["per_tilt"]}
    assert tilts == {(-10, -10): 1, (-10, 10): 1, (10, -10): 1, (10, 10): 1}
    res = subprocess.run(["python3", ROOT / "tools" / "study_table.py", tmp_path / "out"], capture_output=True, text=True)
    assert res.returncode == 0 and "both axes 10 deg" in res.stdout, res.stderr


def test_spec_errors_name_the_key(tmp_path):
    spec = tmp_path / "bad.yml"
    spec.write_text(SPEC.format(scene=ROOT / "studies" / "painting.scene.yml", grid_extra=", rotation_xy_deg: [0]", pose_m=1e-3,
                                control_extra=""))
    res = study("--spec", spec, "--out", tmp_path / "o")
    assert res.returncode != 0 and "grid.rotation_xy_deg" in res.stderr
    typo = tmp_path / "typo.yml"
    typo.write_text(SPEC.format(scene=ROOT / "studies" / "painting.scene.yml", grid_extra="", pose_m=1e-3, control_extra="")
                    .replace("weight: none", "wieght: none"))
    r = study("--spec", typo, "--out", tmp_path / "o")
    assert r.returncode != 0 and "methods.plain.wieght" in r.stderr, r.stderr
    for extra, key in ((", setle: 5", "control.setle"), (", settle: -1", "control.settle")):
        write_spec(typo, control_extra=extra)
        r = study("--spec", typo, "--out", tmp_path / "o")
        assert r.returncode != 0 and key in r.stderr, r.stderr
    for bad in (["--limit", "0"], ["--trace", "-1"], ["--jobs"]):
        r = study("--spec", spec, "--out", tmp_path / "o", *bad)
        assert r.returncode != 0 and bad[0] in r.stderr, (bad, r.stderr)
    missing = study("--spec", tmp_path / "none.yml", "--out", tmp_path / "o")
    assert missing.returncode != 0 and "none.yml" in missing.stderr
    # values out of range and of the wrong type name the key (or the file and line)
    base = SPEC.format(scene=ROOT / "studies" / "painting.scene.yml", grid_extra="", pose_m=1e-3, control_extra="")
    for old, new, needle in (("iterations: 120", "iterations: 120, dt: 0", "control.dt"),
                             ("lateral: 2", "lateral: 100000", "grid.lateral"),
                             ("gain: 2.0}", "gain: -1}", "methods.plain.gain"),
                             ("lateral: 2", "lateral: two", "bad.yml: line 3"),
                             ("depths: [1.9]", "depths: [.nan]", "grid.depths")):
        spec.write_text(base.replace(old, new, 1))
        r = study("--spec", spec, "--out", tmp_path / "o")
        assert r.returncode == 1 and needle in r.stderr and "bad_alloc" not in r.stderr, (new, r.stderr)


def finished_rows(out):
    """Complete rows in a study directory: starts.csv's and its workers' part files'."""
    n = 0
    for f in [out / "starts.csv", *out.glob(".part*")] if out.exists() else []:
        try:
            n += f.read_text().count("\n") - (f.name == "starts.csv")
        except FileNotFoundError:  # removed while looked at
            pass
    return n


def test_sigkill_at_random_instants_loses_no_row_and_redoes_none(tmp_path):
    """The parent killed (SIGKILL, the parent only) at random instants after a row of the run
    has finished, again and again:
    its workers die with it, starts.csv is whole after every kill, the rows finished
    before a kill are not run again, and the final table is the uninterrupted run's."""
    import random
    import signal
    import time
    spec = write_spec(tmp_path / "k.yml")
    spec.write_text(spec.read_text().replace("lateral: 2", "lateral: 4"))  # 16 starts x 2 methods
    clean, _ = run(spec, tmp_path / "clean")
    want = {(r["start"], r["method"]): r for r in csv.DictReader(open(tmp_path / "clean" / "starts.csv"))}
    assert len(want) == 32
    out = tmp_path / "killed"
    rng = random.Random(3)
    kills, ran = 0, []
    for attempt in range(9):  # 8 kills at random instants, then a run to the end
        before = finished_rows(out)
        p = subprocess.Popen([BUILD / "bin" / "phomo-study", "--spec", spec, "--out", out, "--jobs", "2"],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        # kill once a worker has finished a row of this run (an event, not a time: on a busy
        # machine a fixed instant may come before any row), at a random instant after it
        # (more rows finished, in starts.csv and the part files, than before this run started:
        # the rows a killed run left are merged and removed by this one, never counted twice
        # but for the instant between the two, which only makes a kill come early)
        deadline = time.monotonic() + 600
        while p.poll() is None and time.monotonic() < deadline and finished_rows(out) <= before:
            time.sleep(0.02)
        time.sleep(rng.uniform(0.0, 0.5))
        if p.poll() is None and attempt < 8:
            p.send_signal(signal.SIGKILL)
            kills += 1
        _, err = p.communicate()
        todo = [int(line.split(" to run")[0].split()[-1]) for line in err.splitlines() if " to run" in line]
        ran += todo
        # no orphan worker still appending to a part file: the workers die with their parent
        # (a signal delivered when it dies), so wait for them to be gone, for a bounded time
        gone = time.monotonic() + 60
        while True:
            left = subprocess.run(["pgrep", "-f", f"phomo-study --spec {spec} --out {out}"], capture_output=True,
                                  text=True)
            if left.stdout.strip() == "" or time.monotonic() > gone:
                break
            time.sleep(0.02)
        assert left.stdout.strip() == "", left.stdout
        if (out / "starts.csv").exists():
            lines = (out / "starts.csv").read_text().split("\n")
            assert lines[0].startswith("start,method") and lines[-1] == ""  # whole: header to last newline
            assert all(len(x.split(",")) == 13 for x in lines[1:-1])
        if p.returncode == 0:
            break
    assert p.returncode == 0 and kills >= 2, (kills, ran)
    # each run's to-do shrinks (finished rows are kept) and never grows back
    assert all(b <= a for a, b in zip(ran, ran[1:])) and ran[-1] < ran[0], ran
    got = {(r["start"], r["method"]): r for r in csv.DictReader(open(out / "starts.csv"))}
    assert got == want
    assert [f.name for f in out.iterdir() if f.name.startswith(".part")] == []


def test_displacement_starts_config_methods_and_explicit_starts(tmp_path):
    # every sign combination of the thesis's 4.5.1 displacement; a method that is the
    # controller's own configuration; a subset of the methods by name
    spec = tmp_path / "d.yml"
    spec.write_text(f"""scene: {ROOT / "studies" / "painting.scene.yml"}
desired: [0.0, 0.0, 1.2, 0.0, 0.0, 0.0]
displacement: {{translation: [0.05, 0.125, 0.10], rotation_deg: [5, 5, 25]}}
control: {{iterations: 3}}
methods:
  - {{name: default, config: default}}
  - {{name: other, kind: moments, weight: quartic, features: 4dof}}
""")
    res = study("--spec", spec, "--out", tmp_path / "tr", "--trace", 63, "--methods", "default")
    assert res.returncode == 0, res.stderr
    rows = list(csv.DictReader(open(tmp_path / "tr" / "trace_63_default.csv")))
    # start 63: every sign negative; the camera 16.8 cm and 26 deg from the desired pose
    assert abs(float(rows[0]["translation_error_m"]) - (0.05**2 + 0.125**2 + 0.1**2) ** 0.5) < 1e-6
    assert abs(float(rows[0]["rotation_error_deg"]) - 25.98) < 0.02
    assert not (tmp_path / "tr" / "trace_63_other.csv").exists()
    summary, _ = run(spec, tmp_path / "out", "--limit", 2, "--methods", "default")
    assert summary["starts"] == 2 and list(summary["methods"]) == ["default"]
    # a second subset into the same directory keeps the first one's rows
    both, err = run(spec, tmp_path / "out", "--limit", 2, "--methods", "other")
    assert "2 to run (2 done)" in err and list(both["methods"]) == ["default", "other"]
    assert both["methods"]["default"] == summary["methods"]["default"]
    assert summary["displacement"]["translation_m"] == [0.05, 0.125, 0.10]
    assert summary["methods"]["default"]["dof"] == 6 and summary["methods"]["default"]["features"] == 6
    assert summary["methods"]["default"]["weight"] == "-" and summary["methods"]["default"]["lhat"] == "-"
    # the painting does not repeat: its taught view is found nowhere else, claims are made
    assert summary["methods"]["default"]["ambiguous_goal"] is False
    bad = study("--spec", spec, "--out", tmp_path / "o", "--methods", "nosuch")
    assert bad.returncode != 0 and "no method nosuch" in bad.stderr
    # explicit starting poses: the same pose as the desired one is a start at the goal
    spec.write_text(f"""scene: {ROOT / "studies" / "painting.scene.yml"}
desired: [0.0, 0.0, 1.2, 0.0, 0.0, 0.0]
starts: [[0.0, 0.0, 1.2, 0.0, 0.0, 0.0], [0.02, 0.0, 1.2, 0.0, 0.0, 0.0]]
control: {{iterations: 3}}
methods:
  - {{name: other, kind: moments, weight: quartic, features: 4dof}}
""")
    res = study("--spec", spec, "--out", tmp_path / "ex", "--trace", 1)
    assert res.returncode == 0, res.stderr
    rows = list(csv.DictReader(open(tmp_path / "ex" / "trace_1_other.csv")))
    assert abs(float(rows[0]["translation_error_m"]) - 0.02) < 1e-9


def test_displacement_in_view_keeps_the_sign_combinations_that_see_the_whole_target(tmp_path):
    """The thesis's 3.4.1 displacement on a 0.6 m target seen from 1.2 m: the kept sign codes
    are those whose start sees the target's four corners (an independent projection: a convex
    target is wholly in view when its corners are), numbered as in the full 64, and --limit
    takes the first kept ones."""
    import numpy as np
    from phomo_host.plot import rotation  # theta-u to a rotation (Rodrigues), the host's
    scene = tmp_path / "small.scene.yml"
    scene.write_text("camera: {width: 320, height: 240, fovy: 45}\n"
                     "target: {generator: astronaut, width: 0.6, height: 0.6, black_surround: true}\n")
    spec = tmp_path / "v.yml"
    body = f"""scene: {scene}
desired: [0.0, 0.0, 1.2, 0.0, 0.0, 0.0]
displacement: {{{{translation: [1.0, 1.0, 1.0], rotation_deg: [25, 10, 55]{{extra}}}}}}
control: {{{{iterations: 1}}}}
methods:
  - {{{{name: plain, kind: moments, weight: none, features: 4dof}}}}
"""
    spec.write_text(body.format(extra=", in_view: 1.0"))
    summary, _ = run(spec, tmp_path / "o")
    kept = sorted(int(r["start"]) for r in csv.DictReader(open(tmp_path / "o" / "grid.csv")))
    fy = 120 / np.tan(np.radians(22.5))
    expect = []
    for rc in range(8):
        for tc in range(8):
            t = np.array([(-1 if tc >> i & 1 else 1) * v for i, v in enumerate((1.0, 1.0, 1.0))])
            r = np.radians([(-1 if rc >> i & 1 else 1) * v for i, v in enumerate((25, 10, 55))])
            R = rotation(r)  # the start camera in the desired frame; the target 1.2 m ahead
            inside = True
            for cx, cy in ((-0.3, -0.3), (0.3, -0.3), (0.3, 0.3), (-0.3, 0.3)):
                p = R.T @ (np.array([cx, cy, 1.2]) - t)
                u, v = 159.5 + fy * p[0] / p[2], 119.5 + fy * p[1] / p[2]
                inside &= p[2] > 0 and -0.5 <= u <= 319.5 and -0.5 <= v <= 239.5
            if inside:
                expect.append(rc * 8 + tc)
    assert kept == expect and 0 < len(kept) < 64, (kept, expect)
    assert summary["starts"] == len(kept) and summary["displacement"]["in_view"] == 1.0
    limited, _ = run(spec, tmp_path / "l", "--limit", 1)
    assert limited["starts"] == 1
    assert [int(r["start"]) for r in csv.DictReader(open(tmp_path / "l" / "starts.csv"))] == [kept[0]]
    for bad, needle in ((", in_view: 1.5", "displacement.in_view"), (", in_veiw: 1", "displacement.in_veiw")):
        spec.write_text(body.format(extra=bad))
        r = study("--spec", spec, "--out", tmp_path / "b")
        assert r.returncode == 1 and needle in r.stderr, r.stderr


def test_one_study_at_a_time_in_a_directory(tmp_path):
    spec = write_spec(tmp_path / "s.yml")
    first = subprocess.Popen([BUILD / "bin" / "phomo-study", "--spec", spec, "--out", tmp_path / "o", "--jobs", "1"],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        # the first holds the lock once it says what it will run (an event, not a time);
        # stopped there, it cannot finish before the second tries, however busy the machine
        line = "-"
        while line and " to run (" not in line:
            line = first.stderr.readline()
        assert " to run (" in line, "the first study never said what it runs"
        first.send_signal(signal.SIGSTOP)
        second = study("--spec", spec, "--out", tmp_path / "o", "--jobs", "1")
        assert second.returncode == 1 and "another phomo-study is running" in second.stderr, second.stderr
    finally:
        first.send_signal(signal.SIGCONT)
        first.communicate(timeout=300)
    assert first.returncode == 0


def test_every_shipped_spec_loads_and_runs_its_default_from_a_start(tmp_path):
    """Each spec in studies/ parses (every method's keys and values checked), and the
    shipped default runs from its first start (a start of the 4.5.1 set converges in 300
    iterations: the figure docs/results.md reports at 64 starts)."""
    specs = sorted((ROOT / "studies").glob("*.yml"))
    specs = [p for p in specs if not p.name.endswith((".scene.yml", ".ctl.yml"))]
    assert len(specs) >= 13
    import re
    for spec in specs:
        out = tmp_path / spec.stem
        # a spec with servo conditions: its first one (the others differ only in faults)
        text = spec.read_text()
        first = re.search(r"^conditions:\s*\n\s*- \{name: ([^,}\s]+)", text, re.M)
        assert first or "\nconditions:" not in text, spec.name
        pick = ["--conditions", first.group(1)] if first else []
        res = study("--spec", spec, "--out", out, "--jobs", "1", "--limit", "1", "--methods", "default", *pick)
        assert res.returncode == 0, f"{spec.name}: {res.stderr}"
        rows = list(csv.DictReader((out / "starts.csv").open()))
        assert len(rows) == 1 and rows[0]["method"] == "default", spec.name
        if spec.name.startswith(("6dof-451-", "light-")) and "brick" not in spec.name:
            assert rows[0]["converged"] == "1", f"{spec.name}: {rows[0]}"


LIGHT_SPEC = """scene: {scene}
desired: [0.0, 0.0, 1.2, 0.0, 0.0, 0.0]
displacement: {{translation: [0.05, 0.125, 0.10], rotation_deg: [5, 5, 25]}}
control: {{iterations: 300}}
{teach}conditions:
  - {{name: clean}}
  - {{name: darker, faults: {{gain: 0.8}}}}
methods:
  - {{name: default, config: default}}
  - {{name: no_light_model, config: default, homography_photometric: 0, homography_verify_cells: 0}}
"""


def test_conditions_change_the_servoed_frames_only_and_false_claims_are_counted(tmp_path):
    # taught in the clean scene, servoed in each condition; --limit is per condition
    spec = tmp_path / "light.yml"
    spec.write_text(LIGHT_SPEC.format(scene=ROOT / "studies" / "painting.scene.yml", teach=""))
    summary, _ = run(spec, tmp_path / "out", "--limit", 1)
    assert summary["starts"] == 2 and [c["name"] for c in summary["conditions"]] == ["clean", "darker"]
    assert summary["conditions"][1]["faults"]["gain"] == 0.8
    rows = {(r["start"], r["method"]): r for r in csv.DictReader(open(tmp_path / "out" / "starts.csv"))}
    assert set(rows) == {(s, m) for s in ("0", "64") for m in ("default", "no_light_model")}
    grid = {r["start"]: r for r in csv.DictReader(open(tmp_path / "out" / "grid.csv"))}
    assert grid["0"]["condition"] == "0" and grid["64"]["condition"] == "1"
    d = {c["condition"]: c for c in summary["methods"]["default"]["per_condition"]}
    assert d["clean"]["converged"] == 1 and d["darker"]["converged"] == 1, "the light model brings it home"
    assert summary["methods"]["default"]["false_converged"] == 0
    # the same start under the same light: a verdict the controller would have given, checked
    # against the truth (within the criteria)
    assert int(rows[("64", "default")]["claimed"]) >= 0
    assert float(rows[("64", "default")]["claim_translation_error_m"]) < 1e-3
    # without the light model the darker frames are not the taught image: the run fails
    # (held, or brought to a wrong pose, and then counted as a false "converged" if claimed)
    n = {c["condition"]: c for c in summary["methods"]["no_light_model"]["per_condition"]}
    assert n["clean"]["converged"] == 1 and n["darker"]["converged"] == 0
    r = rows[("64", "no_light_model")]
    if int(r["claimed"]) >= 0:
        assert n["darker"]["false_converged"] == 1
    # taught in the darker light too: nothing changed between teach and servo, and the
    # method without the model converges there (the teach key names the taught condition)
    spec.write_text(LIGHT_SPEC.format(scene=ROOT / "studies" / "painting.scene.yml",
                                      teach="teach: {faults: {gain: 0.8}}\n"))
    same, _ = run(spec, tmp_path / "same", "--limit", 1, "--methods", "no_light_model")
    s = {c["condition"]: c for c in same["methods"]["no_light_model"]["per_condition"]}
    assert s["darker"]["converged"] == 1 and same["teach_faults"]["gain"] == 0.8
    bad = tmp_path / "bad.yml"
    bad.write_text(LIGHT_SPEC.format(scene=ROOT / "studies" / "painting.scene.yml", teach="teach: {fault: {}}\n"))
    res = study("--spec", bad, "--out", tmp_path / "b")
    assert res.returncode != 0 and "teach.fault" in res.stderr


def test_a_period_off_goal_on_the_brick_wall_is_held_not_claimed(tmp_path):
    # start 2 of the brick wall's 4.5.1 starts settles a brick along the wall (0.73 m off): the
    # view there lines up brick for brick and verifies cell by cell. It claimed CONVERGED
    # before the views had to match; now it is held (FAULT_GOAL_MISMATCH frames counted) and
    # no run claims a pose it is not at.
    res = study("--spec", ROOT / "studies" / "6dof-451-brick.yml", "--out", tmp_path / "o", "--jobs", "2",
                "--limit", "3", "--methods", "default")
    assert res.returncode == 0, res.stderr
    rows = {r["start"]: r for r in csv.DictReader((tmp_path / "o" / "starts.csv").open())}
    assert set(rows) == {"0", "1", "2"}
    for r in rows.values():
        if int(r["claimed"]) >= 0:
            assert float(r["claim_translation_error_m"]) < 1e-3 and float(r["claim_rotation_error_deg"]) < 0.1, r
    off = rows["2"]
    assert float(off["final_translation_error_m"]) > 0.5, f"start 2 no longer ends a period off: {off}"
    assert int(off["claimed"]) == -1 and int(off["goal_mismatch_frames"]) > 0, off
    assert rows["0"]["converged"] == "1" and int(rows["0"]["goal_mismatch_frames"]) == 0, rows["0"]
    summary = json.loads(res.stdout)
    assert summary["methods"]["default"]["goal_mismatch_runs"] == 1


def test_texture9s_start_24_is_acquired(tmp_path):
    # the first frame's search kept the 32 best grid points, and they were all neighbours of one
    # wrong place (a gain of 0.71 and a bias of 84 there, refused): the camera held at the start,
    # 0.17 m and 26 deg away, for ever. The grid keeps one candidate per neighbourhood now.
    res = study("--spec", ROOT / "studies" / "6dof-451-texture9.yml", "--out", tmp_path / "o", "--methods", "default",
                "--trace", "24")
    assert res.returncode == 0, res.stderr
    rows = list(csv.DictReader((tmp_path / "o" / "trace_24_default.csv").open()))
    assert rows[0]["status"] == "ok", rows[0]
    assert float(rows[-1]["translation_error_m"]) < 1e-3 and float(rows[-1]["rotation_error_deg"]) < 0.1, rows[-1]


LENS_SPEC = """scene: {scene}
desired: [0.0, 0.0, 1.2, 0.0, 0.0, 0.0]
displacement: {{translation: [0.05, 0.125, 0.10], rotation_deg: [5, 5, 25]}}
control: {{iterations: 300}}
criteria: {{ssd: 1.0, pose_m: 1.0e-3, pose_deg: 0.1}}
methods:
  - {{name: default, config: default}}
"""


def test_a_scene_through_a_lens_is_servoed_undistorted(tmp_path):
    # the simulator renders through the lens (the test_lens coefficients: 14 px of barrel at
    # the corners); the study undoes it with the controller's own maps, as phomo-ctl does, and
    # converges as the pinhole camera does (the frames do differ: the taught views are compared).
    results = {}
    for name, lens in (("pinhole", ""), ("lens", ", distortion: [-0.22, 0.05, 0.0008, -0.0005, 0.0]")):
        scene = tmp_path / f"{name}.scene.yml"
        scene.write_text(f"camera: {{width: 320, height: 240, fovy: 45{lens}}}\n"
                         "target: {generator: astronaut, width: 3.5, height: 3.5}\n")
        spec = tmp_path / f"{name}.yml"
        spec.write_text(LENS_SPEC.format(scene=scene))
        summary, _ = run(spec, tmp_path / name, "--limit", "2")
        rows = list(csv.DictReader((tmp_path / name / "starts.csv").open()))
        assert len(rows) == 2, rows
        results[name] = rows
    for name, rows in results.items():
        for r in rows:
            assert r["converged"] == "1", (name, r)
            assert float(r["final_translation_error_m"]) < 1e-4 and float(r["final_rotation_error_deg"]) < 0.01, (name, r)
    import numpy as np
    import matplotlib.image as mpimg
    views = {}
    for name in results:
        assert study("--spec", tmp_path / f"{name}.yml", "--out", tmp_path / f"tr_{name}", "--trace", 0).returncode == 0
        views[name] = mpimg.imread(tmp_path / f"tr_{name}" / "trace_0_desired.png").astype(float) * 255
    assert np.abs(views["lens"] - views["pinhole"]).mean() > 5, "the lens scene rendered no distortion"
