"""The host tools on hand-built logs (gaps, unknown channels, a truncated last event) and
on a log from a short closed-loop run."""
import json
import os
import subprocess
from pathlib import Path

import lcm
import numpy as np
import pytest

from phomo_host import log_cli, logio, plot, types

ROOT = Path(__file__).resolve().parents[2]
BUILD = Path(os.environ.get("PHOMO_BUILD", ROOT / "build"))
VENV_BIN = ROOT / ".venv" / "bin"


def image(seq, w=32, h=24):
    m = types.image_t()
    m.utime, m.width, m.height, m.row_stride = 1000 * seq, w, h, w
    m.pixelformat = types.image_t.PIXEL_FORMAT_GRAY
    m.data = (np.arange(w * h) % 251).astype(np.uint8).tobytes()
    m.size = len(m.data)
    from bot_core import image_metadata_t
    md = image_metadata_t()
    md.key, md.value, md.n = "seq", int(seq).to_bytes(8, "little"), 8
    m.metadata, m.nmetadata = [md], 1
    return m.encode()


def twist(seq, vx):
    t = types.twist_t()
    t.utime, t.image_utime, t.image_seq, t.frame_id = 1000 * seq + 5, 1000 * seq, seq, "camera"
    t.linear, t.angular, t.status = [vx, 0.0, 0.0], [0.0, 0.0, 0.001 * seq], 0
    return t.encode()


def status(seq, mode=0, fault=0, total=500.0, method="moments", nfeatures=4):
    s = types.status_t()
    s.utime, s.image_utime, s.image_seq, s.iteration = 1000 * seq + 6, 1000 * seq, seq, seq
    s.mode, s.fault, s.method, s.nfeatures = mode, fault, method, nfeatures
    s.features = s.desired = s.error = [0.1 / seq, 0.0, 0.0, 0.0, 0.0, 0.0]
    s.error_norm, s.condition, s.ssd = 0.1 / seq, 10.0, -1.0
    s.decode_us, s.step_us, s.total_us, s.deadline_us = 20.0, 100.0, total, 25000.0
    s.deadline_misses, s.misses_in_row, s.images_rejected, s.allocations = 0, 0, 0, 0
    return s.encode()


def write_log(path, events):
    f = lcm.EventLog(str(path), "w", overwrite=True)
    for t, ch, data in events:
        f.write_event(t, ch, data)
    f.close()


@pytest.fixture
def handmade(tmp_path):
    ev = []
    for seq in [1, 2, 3, 5, 6, 9, 10]:  # gaps after 3 and after 6
        t = 1_000_000 + 40_000 * seq
        ev += [(t, "PHOMO_IMAGE", image(seq)), (t + 1, "PHOMO_TWIST", twist(seq, 0.01 * seq)),
               (t + 2, "PHOMO_STATUS", status(seq, fault=1 if seq == 9 else 0, mode=2 if seq == 9 else 0,
                                              total=30000.0 if seq == 10 else 500.0))]
    ev.append((2_000_000, "SOMETHING_ELSE", b"\x01\x02\x03"))  # an unknown channel and type
    path = tmp_path / "hand.lcmlog"
    write_log(path, ev)
    return path


def test_info_counts_gaps_unknown_channels_faults_and_timing(handmade):
    s = log_cli.summarize(str(handmade))
    c = s["channels"]
    assert s["damage"] == [] and s["skipped_bytes"] == 0
    assert c["PHOMO_IMAGE"]["count"] == 7 and c["PHOMO_IMAGE"]["sequence_gaps"] == 2
    assert c["PHOMO_TWIST"]["sequence_gaps"] == 2
    assert c["SOMETHING_ELSE"]["type"] == "unknown" and c["SOMETHING_ELSE"]["undecodable"] == 1
    st = c["PHOMO_STATUS"]
    assert st["modes"] == {"moments": 6, "hold": 1} and st["faults"] == {"watchdog": 1}
    assert st["timing_us"]["total_us"]["max"] == 30000.0
    assert c["PHOMO_IMAGE"]["rate_hz"] == pytest.approx(6 / 0.36, rel=1e-6)


def test_truncated_last_event_is_reported_and_the_rest_kept(handmade, tmp_path):
    data = handmade.read_bytes()
    cut = tmp_path / "cut.lcmlog"
    cut.write_bytes(data[:-10])  # the unknown event loses its tail
    log = logio.read(str(cut))
    assert len(log.damage) == 1 and "past the end" in log.damage[0].error
    assert log.damage[0].skipped == len(data) - 10 - log.damage_offset
    assert len(log.events) == 21  # the 21 events before the damage, all kept
    res = subprocess.run([VENV_BIN / "phomo-log", "info", cut], capture_output=True, text=True)
    assert res.returncode == 3 and f"DAMAGED at byte {log.damage_offset}" in res.stdout


def _offsets(path):
    with logio.Reader(path) as r:
        return [e.offset for e in r]


@pytest.mark.parametrize("where,value", [(24, 0x7FFFFFFF), (24, 0xFFFFFFFF), (24, 5), (20, 0), (20, 0x7FFFFFFF), (0, 0)])
def test_one_damaged_event_in_the_middle_costs_that_event(handmade, tmp_path, where, value):
    """A length field (data 24, channel 20) or the sync word (0) of event 10 of 22 damaged:
    lcm's reader crashed or stopped there; this one loses event 10 only."""
    off = _offsets(handmade)
    data = bytearray(handmade.read_bytes())
    data[off[10] + where:off[10] + where + 4] = value.to_bytes(4, "big")
    bad = tmp_path / "bad.lcmlog"
    bad.write_bytes(bytes(data))
    whole, log = logio.read(str(handmade)), logio.read(str(bad))
    assert [e.offset for e in log.events] == off[:10] + off[11:]
    assert [e.data for e in log.events] == [e.data for e in whole.events[:10] + whole.events[11:]]
    assert len(log.damage) == 1 and log.damage[0].offset == off[10] and log.damage[0].skipped == off[11] - off[10]
    for cmd in (["info", bad], ["info", bad, "--json"], ["export", bad, "--out", tmp_path / "x"]):
        res = subprocess.run([VENV_BIN / "phomo-log", *cmd], capture_output=True, text=True)
        assert res.returncode == 3, res.stderr
    info = json.loads(subprocess.run([VENV_BIN / "phomo-log", "info", bad, "--json"], capture_output=True, text=True).stdout)
    assert info["events"] == 21 and info["damage"][0]["offset"] == off[10]


def test_random_header_damage_costs_exactly_the_damaged_events(handmade, tmp_path):
    """Random bytes in the sync word or a length field of random events, adjacent ones
    included: exactly those events are lost. Random bytes alone are all damage."""
    rng = np.random.default_rng(7)
    off = _offsets(handmade)
    whole = logio.read(str(handmade))
    for trial in range(20):
        data = bytearray(handmade.read_bytes())
        hit = sorted(set(int(k) for k in rng.integers(0, len(off), 4)))
        for k in hit:
            field = int(rng.choice([0, 20, 24]))
            data[off[k] + field:off[k] + field + 4] = rng.integers(0, 256, 4, dtype=np.uint8).tobytes()
        bad = tmp_path / "rand.lcmlog"
        bad.write_bytes(bytes(data))
        log = logio.read(str(bad))
        keep = [k for k in range(len(off)) if k not in hit]
        assert [e.offset for e in log.events] == [off[k] for k in keep], (trial, hit)
        assert [e.data for e in log.events] == [whole.events[k].data for k in keep]
    noise = tmp_path / "noise.lcmlog"
    noise.write_bytes(rng.integers(0, 256, 100000, dtype=np.uint8).tobytes())
    n = logio.read(str(noise))
    assert n.events == [] and n.skipped_bytes == 100000


def test_missing_and_empty_logs_are_named_errors(tmp_path):
    for tool in (["phomo-log", "info"], ["phomo-plot"]):
        extra = ["--out", str(tmp_path / "r")] if tool[0] == "phomo-plot" else []
        res = subprocess.run([VENV_BIN / tool[0], *tool[1:], tmp_path / "nope.lcmlog", *extra], capture_output=True,
                             text=True)
        assert res.returncode == 1 and "nope.lcmlog" in res.stderr, res.stderr
    empty = tmp_path / "empty.lcmlog"
    empty.write_bytes(b"")
    res = subprocess.run([VENV_BIN / "phomo-plot", empty, "--out", tmp_path / "r"], capture_output=True, text=True)
    assert res.returncode == 1 and "no phomo messages" in res.stderr and not (tmp_path / "r").exists()


def test_info_into_a_closed_pipe_is_quiet(handmade):
    res = subprocess.run(f"'{VENV_BIN / 'phomo-log'}' info --json '{handmade}' | head -c 10", shell=True,
                         capture_output=True, text=True)
    assert res.returncode == 0 and "Broken pipe" not in res.stderr and "Traceback" not in res.stderr


def test_export_writes_one_csv_per_channel_and_images(handmade, tmp_path):
    counts, damage = log_cli.export(str(handmade), tmp_path / "x", images=True)
    assert counts["PHOMO_TWIST"] == 7 and damage == []
    # nested fields exported as columns (issue 13: the metadata column held Python reprs)
    head = (tmp_path / "x" / "PHOMO_IMAGE.csv").read_text().splitlines()
    cols = head[0].split(",")
    assert {"metadata_0_key", "metadata_0_value", "metadata_0_seq"} <= set(cols) and "object at" not in "".join(head)
    first = dict(zip(cols, head[1].split(",")))
    assert first["metadata_0_key"] == "seq" and first["metadata_0_seq"] == "1" and first["data"] == "<768 bytes>"
    rows = (tmp_path / "x" / "PHOMO_TWIST.csv").read_text().splitlines()
    assert rows[0].startswith("log_timestamp_us,utime,image_utime") and len(rows) == 8
    assert "linear_0" in rows[0]
    assert len(list((tmp_path / "x" / "images").glob("*.png"))) == 7
    from PIL import Image
    a = np.array(Image.open(tmp_path / "x" / "images" / "1000.png"))
    assert a.shape == (24, 32) and a[0, 5] == 5


def test_compare_finds_the_first_difference(handmade, tmp_path):
    same = log_cli.compare(logio.read(str(handmade)), logio.read(str(handmade)))
    assert same["identical"] and same["compared"] == 7
    ev = [(1_000_000 + 40_000 * s, "PHOMO_TWIST", twist(s, 0.01 * s + (1e-12 if s == 6 else 0))) for s in [1, 2, 3, 5, 6, 9, 10]]
    write_log(tmp_path / "b.lcmlog", ev)
    diff = log_cli.compare(logio.read(str(handmade)), logio.read(str(tmp_path / "b.lcmlog")))
    assert not diff["identical"] and diff["first_difference"]["image_utime"] == 6000 and diff["compared"] == 4
    res = subprocess.run([VENV_BIN / "phomo-log", "compare", handmade, tmp_path / "b.lcmlog"], capture_output=True, text=True)
    assert res.returncode == 1 and "differ at image_utime 6000" in res.stdout


def test_geodesic_area_of_known_paths():
    straight = np.array([[0, 0, 0], [0.5, 0, 0], [1, 0, 0]], float)
    assert plot.geodesic_area(straight) == pytest.approx(0.0)
    # a right-angle detour 1 m out and back over 1 m: a triangle of area 0.5 m^2
    tri = np.array([[0, 0, 0], [0.5, 1, 0], [1, 0, 0]], float)
    assert plot.geodesic_area(tri) == pytest.approx(0.5, rel=1e-9)


@pytest.fixture(scope="module")
def run_log(tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "demo"
    scenes = ROOT / "tests" / "e2e" / "scenes"
    # the run stops on convergence (209 frames idle); the cap leaves room for the holds a loaded
    # machine causes (a run of deadline misses holds a zero twist: 400 frames were not enough beside
    # a sanitizer build and the rest of the suite)
    env = dict(os.environ, OUT=str(out), BUILD=str(BUILD), PY=str(VENV_BIN / "python"), MAX_FRAMES="1500",
               SCENE=str(scenes / "plain4.scene.yml"), CONFIG=str(scenes / "plain4.ctl.yml"))
    res = subprocess.run(["bash", ROOT / "tools" / "demo.sh"], capture_output=True, text=True, env=env, timeout=600)
    assert res.returncode == 0, res.stdout + res.stderr
    return out


def test_plot_of_a_closed_loop_run(run_log, tmp_path):
    res = subprocess.run([VENV_BIN / "phomo-plot", run_log / "run.lcmlog", "--out", tmp_path / "r"], capture_output=True,
                         text=True)
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert set(out["figures"]) == {"errors.png", "latency.png", "condition_modes.png", "velocities.png", "path.png", "images.png"}
    assert out["final_translation_error_m"] < 1e-3 and out["converged"]
    assert isinstance(out["deadline_misses"], int) and out["deadline_misses"] >= 0  # timing: reported, not asserted
    html = (tmp_path / "r" / "index.html").read_text()
    assert all(f'src="{f}"' in html for f in out["figures"])
    # the verdict opens the page; the configuration recorded by the controller is shown
    body = html.split("<body>")[1]
    assert body.startswith("<h1 style='color:#1b7f1b'>CONVERGED</h1>")
    assert "final pose error" in body.split("<h2>")[0] and "deadline misses" in body.split("<h2>")[0]
    assert "<h2>Configuration</h2>" in body and "not in the log" not in body and "&quot;moments&quot;" in body
    assert json.loads((tmp_path / "r" / "summary.json").read_text())["converged"] is True
    # the demo script writes the same report
    assert (run_log / "report" / "index.html").exists()
    info = json.loads(subprocess.run([VENV_BIN / "phomo-log", "info", run_log / "run.lcmlog", "--json"], capture_output=True,
                                     text=True).stdout)
    assert info["channels"]["PHOMO_STATUS"]["modes"]["converged"] >= 1


def test_report_killed_at_random_instants_is_old_or_new_never_broken(run_log, tmp_path):
    """phomo-plot into an existing report, SIGKILLed at random instants: after every kill
    the report is whole (every figure index.html names exists and is not empty), and a run
    to the end replaces it (issue 12: 0-byte PNGs beside the old index.html)."""
    import random
    import signal
    import time
    out = tmp_path / "report"
    cmd = [VENV_BIN / "phomo-plot", run_log / "run.lcmlog", "--out", out]
    assert subprocess.run(cmd, capture_output=True).returncode == 0
    (out / "index.html").write_text((out / "index.html").read_text() + "<!-- old -->")
    rng = random.Random(5)

    def whole():
        page = (out / "index.html").read_text()
        figs = [x.split('"')[0] for x in page.split('src="')[1:]]
        return len(figs) == 6 and all((out / f).stat().st_size > 0 for f in figs)

    for _ in range(5):
        p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(rng.uniform(0.3, 2.5))
        p.send_signal(signal.SIGKILL)
        p.wait()
        assert whole()
    assert subprocess.run(cmd, capture_output=True).returncode == 0
    assert whole() and "<!-- old -->" not in (out / "index.html").read_text()
    assert [f.name for f in tmp_path.iterdir() if f.name.startswith(".report")] == []  # the killed runs' parts removed


@pytest.mark.parametrize("method,n,dof,labels,kind", [
    ("homography", 6, 6, ["tx/Z*", "ty/Z*", "tz/Z*", "thetau_x", "thetau_y", "thetau_z"], "pose error"),
    ("homography", 6, 4, ["X/Z*", "Y/Z*", "Z/Z*", "(0) tilt x", "(0) tilt y", "-phi_z"], "pose error"),
    ("moments", 6, 6, ["xn", "yn", "an", "rs_p1", "rs_p2", "alpha"], "feature errors"),
    ("hybrid", 4, 4, ["xn", "yn", "an", "alpha"], "feature errors"),
    ("patch", 6, 6, ["xn", "yn", "an", "tx", "ty", "alpha"], "patch feature errors"),
    ("patch", 4, 4, ["xn", "yn", "an", "alpha"], "patch feature errors")])
def test_monitor_and_report_name_what_each_kind_drives_to_zero(tmp_path, method, n, dof, labels, kind):
    """Issue 24: the monitor and the report named the moment features for the homography's
    pose error, and the monitor never showed CONVERGED once the plant stopped."""
    from phomo_host import monitor
    conf = types.config_t()
    conf.utime, conf.source, conf.desired_dir, conf.text = 1, "test.yml", "taught", ""
    conf.settings_json = json.dumps({"method": method, "dof": dof})
    ev = [(1_000_000, "PHOMO_CONFIG", conf.encode())]
    mode = types.status_t.MODE_HOMOGRAPHY if method == "homography" else types.status_t.MODE_MOMENTS
    for seq in range(1, 6):
        t = 1_000_000 + 40_000 * seq
        ev += [(t, "PHOMO_IMAGE", image(seq)), (t + 1, "PHOMO_TWIST", twist(seq, 0.01)),
               (t + 2, "PHOMO_STATUS", status(seq, mode=types.status_t.MODE_CONVERGED if seq == 5 else mode,
                                              method=method, nfeatures=n))]
    path = tmp_path / "run.lcmlog"
    write_log(path, ev)
    res = subprocess.run([VENV_BIN / "phomo-plot", path, "--out", tmp_path / "r"], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert summary["error_labels"] == labels and summary["error_kind"].startswith(kind), summary
    # the monitor on the same messages: the labels, then the watchdog's hold after convergence
    st = monitor.State()
    st.on_config(conf)
    for _, ch, data in ev:
        m = types.decode(data)
        if ch == "PHOMO_STATUS":
            st.on_status(m)
        elif ch == "PHOMO_TWIST":
            st.on_twist(m)
    snap = st.snapshot(st.last_status_wall)
    assert list(snap["errors"]) == labels and snap["error_kind"].startswith(kind)
    assert snap["verdict"] == "converged"
    hold = types.status_t.decode(status(6, mode=types.status_t.MODE_HOLD, fault=types.status_t.FAULT_WATCHDOG,
                                        method=method, nfeatures=n))
    st.on_status(hold)
    assert st.snapshot(st.last_status_wall)["verdict"] == "converged, then holding: watchdog"
    screen = monitor.render(st.snapshot(st.last_status_wall))
    assert labels[0] in screen and kind in screen


def test_the_monitor_says_the_controller_searches_while_it_does():
    """MODE_ACQUIRING (the search beside the frame path) is a hold with a zero twist, not
    servoing degraded; the monitor says so and how many searches ran and how long the last took."""
    from phomo_host import monitor
    st = monitor.State()
    s = types.status_t.decode(status(1, mode=types.status_t.MODE_ACQUIRING, fault=types.status_t.FAULT_ACQUIRING,
                                     method="homography", nfeatures=6))
    st.on_status(s)
    snap = st.snapshot(st.last_status_wall)
    assert snap["verdict"].startswith("searching for the taught image"), snap["verdict"]
    assert snap["mode"] == "acquiring" and snap["fault"] == "acquiring"
    s.acquisitions, s.acquisition_us = 2, 153_000.0
    s.mode, s.fault = types.status_t.MODE_HOMOGRAPHY, 0
    st.on_status(s)
    screen = monitor.render(st.snapshot(st.last_status_wall))
    assert "SERVOING (HOMOGRAPHY)" in screen and "searches 2" in screen and "153.0 ms" in screen, screen


def test_instance_ids_print_as_phomo_ctl_prints_them():
    # phomo-ctl prints its instance as 16 hex digits of the unsigned value; a negative int64
    # printed "-5dc30fd17bcfa869" in the monitor
    assert types.instance_hex(-0x5dc30fd17bcfa869) == "a23cf02e84305797"
    assert types.instance_hex(0x7E57) == "0000000000007e57"
