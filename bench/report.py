#!/usr/bin/env python3
"""Turns the JSON of the benchmark scripts into a table, prints it, and replaces its section
(between `<!-- NAME:begin -->` and `<!-- NAME:end -->`) in bench/RESULTS.md."""
import datetime
import json
import os
import platform
import re
import statistics
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
RESULTS = os.path.join(HERE, "RESULTS.md")


def machine():
    cpu = "unknown CPU"
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return f"{platform.node()}: {cpu}, {os.cpu_count()} cores, {platform.system()} {platform.release()}"


def write_section(name, command, body):
    date = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, cwd=HERE).stdout.strip()
    text = f"<!-- {name}:begin -->\nCommand: `{command}`  \nMachine: {machine()}  \nDate: {date}, commit {rev or 'unknown'}\n\n{body}\n<!-- {name}:end -->"
    old = open(RESULTS).read() if os.path.exists(RESULTS) else "# Benchmark results\n"
    pat = re.compile(rf"<!-- {name}:begin -->.*?<!-- {name}:end -->", re.S)
    new = pat.sub(lambda _: text, old) if pat.search(old) else old.rstrip() + "\n\n" + text + "\n"
    with open(RESULTS, "w") as f:
        f.write(new)


def vision(args):
    """Reads the runs of bench/vision-rounds.sh: one serial run of each side, and rounds of
    parallel runs in which ravs and OpenCV alternate."""
    (d,) = args
    load = lambda name: {r["size"]: r for r in json.load(open(os.path.join(d, name)))}
    rounds = sorted(int(f.split(".")[1]) for f in os.listdir(d) if f.startswith("ravs-n."))
    if not rounds:
        raise SystemExit(f"{d}: no parallel rounds (ravs-n.R.json)")
    s, c1 = load("ravs-1.json"), load("cv-1.json")
    p = [load(f"ravs-n.{r}.json") for r in rounds]
    cn = [load(f"cv-n.{r}.json") for r in rounds]
    # ravs's edges alone (--no-corners) in the same rounds, where the run has them.
    edges_only = all(os.path.exists(os.path.join(d, f"ravs-e.{r}.json")) for r in rounds)
    pe = [load(f"ravs-e.{r}.json") for r in rounds] if edges_only else [{} for _ in rounds]
    threads, cv_threads = next(iter(p[0].values()))["threads"], next(iter(cn[0].values()))["threads"]
    simd = next(iter(p[0].values()))["simd"]
    cv_cpu = next(iter(cn[0].values())).get("cpu")
    med = statistics.median
    lines = [
        f"ravs and OpenCV alternate in {len(rounds)} rounds at {threads} threads; each figure is the median over the rounds "
        f"of the round's median, and each ratio the median of the rounds' own ratios. ravs's CPU kernels: {simd}. "
        "OpenCV runs GaussianBlur + Canny (L2) at its usual thresholds 50/150 and, in the same rounds, at the thresholds "
        "(50 s, 150 s) that give ravs's edge-pixel count."
        + (" ravs's edges alone (corners off, like for like with Canny) run in the same rounds." if edges_only else "")
        + (f" OpenCV's CPU features (* dispatched, ? disabled): {cv_cpu}." if cv_cpu else ""),
        "",
        "| size | edge pixels: ravs / OpenCV 50-150 | ravs 1 thread | ravs %d threads | speed-up | OpenCV blur+Canny (%d thr) | at ravs's edge count | + cornerHarris | ravs / Canny | ravs / Canny at the same edges | ravs / Canny+Harris |"
        % (threads, cv_threads)
        + (" ravs edges alone | edges alone / Canny at the same edges |" if edges_only else ""),
        "|---|---|---|---|---|---|---|---|---|---|---|" + ("---|---|" if edges_only else ""),
    ]
    matched = lambda cr, size: cr[size].get("canny_matched", {}).get("median_ms", float("nan"))
    per_round = lambda size: [(pr[size]["total"]["median_ms"], cr[size]["canny"]["median_ms"], cr[size]["canny_harris"]["median_ms"], matched(cr, size)) for pr, cr in zip(p, cn)]
    # (edges alone, OpenCV at the same edge count) per round.
    alone = lambda size: [(er[size]["total"]["median_ms"], matched(cr, size)) for er, cr in zip(pe, cn)]
    alone_cells = lambda size: f" {med(a for a, _ in alone(size)):.2f} ms | {med(a / m for a, m in alone(size)):.2f} |" if edges_only else ""
    for size in s:
        ts = s[size]["total"]["median_ms"]
        rs = per_round(size)
        tp, cc, ch, cm = (med(r[i] for r in rs) for i in range(4))
        rc, rh, rm = med(r[0] / r[1] for r in rs), med(r[0] / r[2] for r in rs), med(r[0] / r[3] for r in rs)
        edges = f"{s[size]['edge_pixels']} / {cn[0][size].get('edge_pixels', '-')}"
        lines.append(f"| {size} | {edges} | {ts:.2f} ms | {tp:.2f} ms | {ts / tp:.2f}x | {cc:.2f} ms | {cm:.2f} ms | {ch:.2f} ms | {rc:.2f} | {rm:.2f} | {rh:.2f} |" + alone_cells(size))
    lines += ["", "OpenCV with 1 thread: " + ", ".join(f"{k} Canny {v['canny']['median_ms']:.2f} ms, +Harris {v['canny_harris']['median_ms']:.2f} ms" for k, v in c1.items())]
    m = [f"{k} {v['matched']['low']:.1f}/{v['matched']['high']:.1f} ({v['matched']['edge_pixels']} edge pixels)" for k, v in cn[0].items() if "matched" in v]
    if m:
        lines += ["", "OpenCV's thresholds at ravs's edge count: " + ", ".join(m)]
    lines.append("")
    largest = list(s)[-1]
    lines += [
        f"The rounds at {largest}, {threads} threads:",
        "",
        "| round | ravs | OpenCV blur+Canny | at ravs's edge count | + cornerHarris | ravs / Canny | ravs / Canny at the same edges | ravs / Canny+Harris |"
        + (" ravs edges alone | edges alone / Canny at the same edges |" if edges_only else ""),
        "|---|---|---|---|---|---|---|---|" + ("---|---|" if edges_only else ""),
    ]
    edges_rounds = alone(largest) if edges_only else []
    for i, (r, (tp, cc, ch, cm)) in enumerate(zip(rounds, per_round(largest))):
        tail = f" {edges_rounds[i][0]:.2f} ms | {edges_rounds[i][0] / cm:.2f} |" if edges_only else ""
        lines.append(f"| {r} | {tp:.2f} ms | {cc:.2f} ms | {cm:.2f} ms | {ch:.2f} ms | {tp / cc:.2f} | {tp / cm:.2f} | {tp / ch:.2f} |" + tail)
    stages = list(p[0][largest]["stages"].keys())
    lines += ["", "ravs per stage, %d threads (median over the rounds of each round's median / p99, ms; corners run beside hysteresis and chains, so the stages add up to more than the total):" % threads, ""]
    lines.append("| size | " + " | ".join(stages) + " | total |")
    lines.append("|---|" + "---|" * (len(stages) + 1))
    for size in s:
        cell = lambda get: f"{med(get(pr[size])['median_ms'] for pr in p):.2f} / {med(get(pr[size])['p99_ms'] for pr in p):.2f}"
        cells = [cell(lambda r, k=k: r["stages"][k]) for k in stages]
        lines.append(f"| {size} | " + " | ".join(cells) + f" | {cell(lambda r: r['total'])} |")
    return "\n".join(lines)


def bsds(args):
    lines = [
        "| detector | ODS R | ODS P | ODS F | OIS F | AP | EP/image | ECD/EP | ECD/NFCD |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for path in args:
        r = json.load(open(path))
        s = r["summary"]
        lines.append(
            f"| {r['source']} | {s['ods']['recall']:.3f} | {s['ods']['precision']:.3f} | {s['ods']['f']:.3f} | {s['ois']['f']:.3f} | "
            f"{s['ap']:.3f} | {r['ep_mean']:.0f} | {r['ecd_per_ep']:.4f} | {r['ecd_per_nfcd']:.4f} |"
        )
    return "\n".join(lines)


def paper(args):
    """Reads `ravs eval paper --json`: every detector beside the paper's own run time, and the
    serial/parallel table."""
    (path,) = args
    r = json.load(open(path))
    lines = [
        f"{r['images']} images, standard BSDS protocol (99 thresholds, tolerance 0.75% of the diagonal, thinned); "
        f"ravs's times are CPU, {r['threads']} threads, {r['simd']} kernels, per image incl. chains and corners; "
        "the paper's are its GPU (RTX 3080) on its own test set.",
        "",
        "| detector (paper's name) | ravs | ODS F | OIS F | AP | EP | NFCD | ECD | ECD/EP | ECD/NFCD | ms/image | paper ms/image |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for d in r["detectors"]:
        paper = f"{d['paper_ms']:.2f}" if d["paper_ms"] is not None else "-"
        lines.append(
            f"| {d['name']} | `{d['detector']}` | {d['ods']:.3f} | {d['ois']:.3f} | {d['ap']:.3f} | {d['ep']:.0f} | {d['nfcd']:.0f} | "
            f"{d['ecd']:.0f} | {d['ecd_per_ep']:.4f} | {d['ecd_per_nfcd']:.4f} | {d['ms_per_image']:.2f} | {paper} |"
        )
    stages = [s[0] for s in r["sizes"][0]["stages"]]
    lines += [
        "",
        f"BFS-Canny, serial (1 thread) against parallel ({r['threads']} threads): median ms per frame, serial / parallel (speed-up):",
        "",
        "| size | edge pixels | " + " | ".join(stages) + " |",
        "|---|---|" + "---|" * len(stages),
    ]
    for s in r["sizes"]:
        cells = [f"{a:.2f} / {b:.2f} ({a / b:.2f}x)" if b > 0.005 else f"{a:.2f} / {b:.2f}" for _, a, b in s["stages"]]
        lines.append(f"| {s['size']} | {s['edge_pixels']} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def conformance(args):
    got_path, expected_dir = args
    r = json.load(open(got_path))["summary"]
    exp = [float(v) for v in open(os.path.join(expected_dir, "eval_bdry.txt")).read().split()]
    names = ["ODS threshold", "ODS R", "ODS P", "ODS F", "OIS R", "OIS P", "OIS F", "AP"]
    got = [r["ods"]["threshold"], r["ods"]["recall"], r["ods"]["precision"], r["ods"]["f"], r["ois"]["recall"], r["ois"]["precision"], r["ois"]["f"], r["ap"]]
    lines = ["| figure | official MATLAB | ravs | difference |", "|---|---|---|---|"]
    for n, e, g in zip(names, exp, got):
        lines.append(f"| {n} | {e:.6f} | {g:.6f} | {g - e:+.6f} |")
    return "\n".join(lines)


def kinematics(args):
    r = json.load(open(args[0]))
    lines = [f"{r['cycles']} cycles of 1 ms, KR 16-2 driven by a slowly turning camera twist; "
             "`servo_law` is once per vision frame (correspondence of 20 corners to 4 points, the "
             "target-motion filter, the law with feedforward).", "",
             "| part | median µs | p99 µs | max µs | share of the 1 ms cycle (p99) |", "|---|---|---|---|---|"]
    for name in ("jacobian", "dls", "limits", "total", "servo_law"):
        s = r["stages"][name]
        lines.append(f"| {name} | {s['median_us']:.2f} | {s['p99_us']:.2f} | {s['max_us']:.2f} | {s['p99_us'] / 10:.2f}% |")
    for i, f in enumerate(args[1:]):
        m = json.load(open(f))
        if i == 0:
            lines += ["", "Simulated scenarios (`ravs sim NAME --json`; wall time on this machine, vision on 1 thread):", "",
                      "| scenario | features | simulated s | frames | wall s | converged | final error px |", "|---|---|---|---|---|---|---|"]
        sim_s = m["frames"] / 110.0
        lines.append(f"| {m['scenario']} | {'ideal' if m['ideal_features'] else 'detected'} | {sim_s:.1f} | {m['frames']} | {m['wall_s']:.2f} | {m['converged']} | {m['final_error_px']:.3f} |")
    return "\n".join(lines)


def ipc(args):
    r = json.load(open(args[0]))
    f = lambda s: f"{s['median_us']:.1f} / {s['p99_us']:.1f} / {s['max_us']:.1f}"
    lines = ["One-way latency, µs (median / p99 / max); publisher and busy-polling subscriber in two threads, "
             "through iceoryx2's inter-process service. ravs = FramePublisher/FrameReader (loan, header, send, "
             "wake-up event; header check, gap and drop counting); raw = the same service and QoS, bare calls; "
             "raw + event = the same plus the wake-up notification ravs sends (like for like); "
             "Unix socket = the copying baseline.", "",
             "| payload | bytes | ravs | raw iceoryx2 | raw + event | Unix socket | ravs / raw | ravs / (raw + event) | size / 64 B (ravs) |", "|---|---|---|---|---|---|---|---|---|"]
    base = r["latency"][0]["ravs"]["median_us"]
    for row in r["latency"]:
        ratio = row["ravs"]["median_us"] / row["iceoryx2"]["median_us"]
        like = row["ravs"]["median_us"] / row["iceoryx2_event"]["median_us"]
        lines.append(f"| {row['payload']} | {row['bytes']} | {f(row['ravs'])} | {f(row['iceoryx2'])} | {f(row['iceoryx2_event'])} | {f(row['unix_socket'])} | {ratio:.2f} | {like:.2f} | {row['ravs']['median_us'] / base:.2f} |")
    lines.append("")
    lines.append("Ratios are of medians.")
    if r["pipeline"]:
        lines += ["", "Camera-to-features with `ravs-camera` (synthetic 4096x2160 grey, asked 110 Hz) and `ravs-vision` "
                  "(CPU pipeline, 2 threads) as processes, from the feature sets' timestamps; ms (median / p99 / max). "
                  "The camera's rendering shares the two cores with vision.", "",
                  "| stage | ms |", "|---|---|"]
        for st in r["pipeline"]:
            ms = st["ms"]
            lines.append(f"| {st['stage']} | {ms['median_ms']:.1f} / {ms['p99_ms']:.1f} / {ms['max_ms']:.1f} |")
    return "\n".join(lines)


def calibrate(args):
    import glob, math, statistics
    root = args[0]
    def rot(v):
        th = math.radians(math.sqrt(sum(x * x for x in v)))
        if th == 0:
            return (1.0, 0.0, 0.0, 0.0)
        ax = [math.radians(x) / th for x in v]
        return (math.cos(th / 2), *(a * math.sin(th / 2) for a in ax))
    def angle(a, b):
        qa, qb = rot(a), rot(b)
        d = abs(sum(x * y for x, y in zip(qa, qb)))
        return math.degrees(2 * math.acos(min(1.0, d)))
    def toml_numbers(path):
        vals = {}
        for line in open(path):
            if "=" in line and not line.startswith("#"):
                k, v = (x.strip() for x in line.split("=", 1))
                vals[k] = json.loads(v) if v.startswith("[") else float(v)
        return vals
    def errors(m, t):
        return [100 * abs(m["fx"] / t["fx"] - 1), 100 * abs(m["fy"] / t["fy"] - 1), abs(m["cx"] - t["cx"]), abs(m["cy"] - t["cy"])]
    mean = lambda xs: sum(xs) / len(xs)
    sets = {}
    for d in glob.glob(os.path.join(root, "*-s*")):
        name, seed = os.path.basename(d).rsplit("-s", 1)
        sets.setdefault(name, []).append((int(seed), d))
    key = lambda n: (int(n.rsplit("-", 1)[1]), n)
    lines = ["Rendered views (`ravs calibrate render`: σ = 2 grey levels of noise, 0.8 px blur, a 30% lighting "
             "gradient, radial and tangential distortion; the same images for both tools), each set rendered with "
             "several seeds. Errors against the rendering's truth, as means over the seeds; where the tools found "
             "different views, both are compared on the views both found. ravs estimates k1 k2 p1 p2 with k3 fixed "
             "(its corners re-found in the board plane, 2 rounds), OpenCV with CALIB_FIX_K3 (findChessboardCorners + "
             "cornerSubPix 11x11).", "",
             "| views | tool | seeds | found (mean) | detect ms / view | calibrate ms | fx err % | fy err % | cx err px | cy err px | RMS px |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    wins = ["", "Seeds in which ravs's error is at most OpenCV's:", "", "| views | fx | fy | cx | cy |", "|---|---|---|---|---|"]
    hand = ["", "Hand-eye (camera on the flange) from the same views and the rendered flange poses, means over the seeds (ravs's error at most OpenCV's in k of n seeds):", "",
            "| views | method | ravs rotation err ° | OpenCV rotation err ° | ravs translation err mm | OpenCV translation err mm | ravs ≤ OpenCV (rotation, translation) |",
            "|---|---|---|---|---|---|---|"]
    sigma = []
    for name in sorted(sets, key=key):
        runs = sorted(sets[name])
        label = name.replace("-", ", ") + " views"
        per_tool = {"ravs": [], "OpenCV": []}
        found = {"ravs": [], "OpenCV": []}
        timing = {"ravs": ([], []), "OpenCV": ([], [])}
        he_err = {}
        sds = []
        for seed, d in runs:
            t = toml_numbers(os.path.join(d, "truth.toml"))
            he = toml_numbers(os.path.join(d, "hand_eye_truth.toml"))
            r, o = json.load(open(os.path.join(d, "ravs.json"))), json.load(open(os.path.join(d, "opencv.json")))
            same = os.path.join(root, "common", os.path.basename(d))
            rc, oc = (json.load(open(os.path.join(same, f))) for f in ("ravs.json", "opencv.json")) if os.path.isdir(same) else (r, o)
            for tool, m, mc in (("ravs", r, rc), ("OpenCV", o, oc)):
                per_tool[tool].append(errors(mc, t) + [mc["rms_px"]])
                found[tool].append(m["views"])
                timing[tool][0].append(m["detect_ms_median"])
                timing[tool][1].append(m["calibrate_ms"])
            sd = r["std_dev"]
            sds.append((100 * sd["fx"] / r["fx"], sd["cx"], sd["cy"]))
            for k, method in (("tsai", "Tsai-Lenz"), ("park", "Park-Martin"), ("daniilidis", "Daniilidis")):
                ours = json.load(open(os.path.join(d, f"he-{k}.json")))
                cv = o["hand_eye"][method]
                dt = lambda v: 1e3 * math.sqrt(sum((a - b) ** 2 for a, b in zip(v, he["translation_m"])))
                he_err.setdefault(method, []).append((angle(ours["theta_u_deg"], he["theta_u_deg"]), angle(cv["theta_u_deg"], he["theta_u_deg"]), dt(ours["translation_m"]), dt(cv["translation_m"])))
        for tool in ("ravs", "OpenCV"):
            e = per_tool[tool]
            lines.append(f"| {label} | {tool} | {len(runs)} | {mean(found[tool]):.1f} | {statistics.median(timing[tool][0]):.1f} | {statistics.median(timing[tool][1]):.1f} | "
                         + " | ".join(f"{mean([x[i] for x in e]):.{p}f}" for i, p in ((0, 4), (1, 4), (2, 3), (3, 3), (4, 3))) + " |")
        n = len(runs)
        wins.append(f"| {label} | " + " | ".join(f"{sum(per_tool['ravs'][s][i] <= per_tool['OpenCV'][s][i] for s in range(n))} of {n}" for i in range(4)) + " |")
        for method, v in he_err.items():
            rw, tw = sum(x[0] <= x[1] for x in v), sum(x[2] <= x[3] for x in v)
            hand.append(f"| {label} | {method} | {mean([x[0] for x in v]):.4f} | {mean([x[1] for x in v]):.4f} | {mean([x[2] for x in v]):.3f} | {mean([x[3] for x in v]):.3f} | {rw}, {tw} of {n} |")
        sigma.append(f"{label} {mean([x[0] for x in sds]):.4f}% / {mean([x[1] for x in sds]):.3f} / {mean([x[2] for x in sds]):.3f} px")
    lines += wins
    lines += ["", "ravs's own standard deviations (its covariance, mean over the seeds) of fx / cx / cy: " + "; ".join(sigma) + "."]
    return "\n".join(lines + hand)


def cyclictest(path):
    """Percentiles (µs) from cyclictest's histogram output (-h)."""
    counts, overflow = {}, 0
    for line in open(path):
        if line.startswith("# Histogram Overflows"):
            overflow = int(line.split(":")[1].split()[0])
        elif line[:1].isdigit():
            us, n = line.split()[:2]
            counts[int(us)] = counts.get(int(us), 0) + int(n)
    total = sum(counts.values()) + overflow
    def q(p):
        seen = 0
        for us in sorted(counts):
            seen += counts[us]
            if seen >= p * total:
                return float(us)
        return float("inf")
    mx = max((us for us, n in counts.items() if n), default=0.0)
    # A wake-up a whole period late is an overrun for any cycle, however little it does.
    late = overflow + sum(n for us, n in counts.items() if us >= 1000)
    return {"p50": q(0.5), "p99": q(0.99), "p999": q(0.999), "max": float("inf") if overflow else float(mx), "cycles": total, "late": late}


def cycle(args):
    (d,) = args
    import glob
    import statistics
    lines = [
        "Medians over the rounds of each figure (µs).",
        "",
        "| run | rounds x cycles | overruns (cyclictest ≥ 1 ms late) | lost | wake-up p50 / p99 / p99.9 / max | cyclictest p50 / p99 / p99.9 / max | wake-up p99 minus cyclictest p99 | round trip p50 / p99 / max | compute p50 / p99 |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    med = lambda xs: statistics.median(xs)
    def merged(rows, key=None):
        pick = (lambda r: r[key]) if key else (lambda r: r)
        return {q: med([pick(r)[q] for r in rows]) for q in ("p50", "p99", "p999", "max")}
    fmt = lambda p: " / ".join("inf" if v == float("inf") else f"{v:.0f}" for v in (p["p50"], p["p99"], p["p999"], p["max"]))
    conditions = [("idle", "idle, mock polling"), ("idle-sleeping", "idle, mock sleeping"), ("loaded", "vision on the mock's core, mock sleeping")]
    for name, what in conditions:
        runs = sorted(glob.glob(os.path.join(d, f"{name}.*.json")))
        floors = sorted(glob.glob(os.path.join(d, f"{name}-floor.*.cyclictest")))
        rs = [json.load(open(p)) for p in runs]
        cs = [cyclictest(p) for p in floors]
        w, b, k, c = merged(rs, "wakeup_latency_us"), merged(rs, "bus_roundtrip_us"), merged(rs, "compute_us"), merged(cs)
        lines.append(
            f"| {what} | {len(rs)} x {rs[0]['cycles']} | {sum(r['overruns'] for r in rs)} ({sum(c['late'] for c in cs)}) | {sum(r['lost_cycles'] for r in rs)} | {fmt(w)} | {fmt(c)} | {w['p99'] - c['p99']:+.0f} | "
            f"{b['p50']:.0f} / {b['p99']:.0f} / {b['max']:.0f} | {k['p50']:.1f} / {k['p99']:.1f} |"
        )
    lines += [
        "",
        "The mock runs on CPU 0, standing in for drives that answer in hardware. Polling (`--busy-poll`, normal scheduler:",
        "a real-time spinner starves the softirq thread that hands it the frames), it answers as an ESC would, within µs.",
        "Sleeping in recv (SCHED_FIFO 70), each answer also pays the wake-up of an idle vCPU, a cyclictest-sized latency",
        "in this VM (loaded, the vCPU never idles). The master always polls its socket, up to its 750 µs timeout.",
        "Wake-up latency: how late the cycle thread (SCHED_FIFO 80, pinned to CPU 1, memory locked) woke at its absolute",
        "deadline; cyclictest (`-m -p 80 -i 1000 -a 1`) ran with the same priority and CPU right before each round, under the",
        "same load. Round trip: SOEM's send to receive of the process-data frame (LRW for 6 drives plus the DC time datagram)",
        "through the veth to the mock and back. Compute: the rest of the cycle (limiter, CiA 402, PDO packing). Overruns,",
        "lost cycles (wrong working counter or no frame within the timeout) and cyclictest's wake-ups at least a period late",
        "(an overrun for any cycle: this VM's stalls) are summed over the rounds.",
    ]
    return "\n".join(lines)


def gpu(args):
    g, n, c = (json.load(open(p)) for p in args)
    by = lambda rows: {r["size"]: r for r in rows}
    g, n, c = by(g), by(n), by(c)
    device = next(iter(g.values()))["device"]
    software = "llvmpipe" in device or "(Cpu," in device
    lines = [f"Device: {device}", ""]
    if software:
        lines += ["**A software Vulkan device (Mesa's lavapipe): these figures show that the path runs, not how fast a GPU is.**", ""]
    stages = ["gaussian", "gradient", "nms", "thresholds", "hysteresis", "corners", "chains"]
    lines.append("| size | " + " | ".join(stages) + " | frame, no chains | frame with chains | CPU path (%d thr) | CPU / GPU |" % next(iter(c.values()))["threads"])
    lines.append("|---|" + "---|" * (len(stages) + 4))
    for size, r in g.items():
        cells = [f"{r['stages'][k]['median_ms']:.3f}" for k in stages]
        e2e, full, cpu = n[size]["total"]["median_ms"], r["total"]["median_ms"], c[size]["total"]["median_ms"]
        lines.append(f"| {size} | " + " | ".join(cells) + f" | {e2e:.3f} (p99 {n[size]['total']['p99_ms']:.3f}) | {full:.3f} | {cpu:.2f} | {cpu / e2e:.2f}x |")
    lines += ["", "Median milliseconds. Stages gaussian to corners are device time (timestamp queries; 0 where the adapter has none); thresholds (waiting for the histograms, choosing them) and chains (tracing on the host) are host time. A frame is upload, every dispatch, readback of the edge map, the corners and (with chains) the edge list, and the host's ranking and tracing. GPU output was checked equal to the CPU path's at every size in the same run."]
    return "\n".join(lines), ("gpu-lavapipe" if software else "gpu")


def main():
    kind, command, *files = sys.argv[1:]
    body = {"vision": vision, "vision-detailed": vision, "vision-avx2": vision, "vision-detailed-avx2": vision, "vision-portable": vision, "vision-detailed-portable": vision, "vision-native": vision, "bsds": bsds, "paper": paper, "conformance": conformance, "kinematics": kinematics, "ipc": ipc, "calibrate": calibrate, "cycle": cycle, "gpu": gpu}[kind](files)
    if isinstance(body, tuple):
        body, kind = body
    print(body)
    write_section(kind, command, body)


if __name__ == "__main__":
    main()
