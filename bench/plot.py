#!/usr/bin/python3
"""Plots and the Results summary of a bench run (see bench/README.md).

Reads bench/results/{sweep.csv,scaling.csv} (bench_render --sweep-csv/--scaling-csv) and writes
bench/results/time_vs_error.png and bench/results/scaling.png. With the run's JSON
(bench_render --json), the bench_bounds JSON and run.sh's run_info.json it also writes
bench/results/results.md, and with --readme FILE splices that between the Results markers of FILE.

Needs only the standard library and matplotlib (Debian: python3-matplotlib).
"""
import argparse
import csv
import json
import math
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
RESULTS = os.path.join(HERE, "results")
BEGIN, END = "<!-- results:begin -->", "<!-- results:end -->"
# Errors at or below this are drawn at it (an exact depth has no place on a log axis).
ERROR_FLOOR = 1e-17


def read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def tol_label(t):
    if abs(t - 2 / 1024) < 1e-15:
        return "2/1024"
    return "%g" % t


def plot_sweep(rows, out):
    fig, ax = plt.subplots(figsize=(7, 5))
    scenes = []
    for r in rows:
        if r["scene"] not in scenes:
            scenes.append(r["scene"])
    for scene in scenes:
        pts = sorted(((float(r["tolerance"]), float(r["max_error"]), float(r["median_ms"]), r["within_tolerance"])
                      for r in rows if r["scene"] == scene), reverse=True)
        xs = [max(e, ERROR_FLOOR) for _, e, _, _ in pts]
        ys = [m for _, _, m, _ in pts]
        (line,) = ax.plot(xs, ys, marker="o", label=scene + ": max error")
        ax.plot([t for t, _, _, _ in pts], ys, marker="x", linestyle=":", alpha=0.45, color=line.get_color(),
                label=scene + ": tolerance asked")
        # Points with the same error (e.g. closed-form roots) share one label.
        groups = []
        for (tol, _, _, within), x, y in zip(pts, xs, ys):
            text = tol_label(tol) + ("" if within == "true" else " (NOT within)")
            if groups and abs(math.log10(x) - math.log10(groups[-1][1])) < 0.05:
                groups[-1][0].append(text)
            else:
                groups.append([[text], x, y])
        for texts, x, y in groups:
            ax.annotate("tol " + ", ".join(texts), (x, y), textcoords="offset points", xytext=(4, 4), fontsize=7,
                        color=line.get_color())
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("depth error: max |Z - Z_exact| over hit pixels (world units); dotted: the tolerance")
    ax.set_ylabel("median render time (ms)")
    ax.set_title("barcast: time vs depth error, 1024x1024 orthographic\n(one point per tolerance; errors <= %g drawn at %g)"
                 % (ERROR_FLOOR, ERROR_FLOOR), fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)


def plot_scaling(rows, out):
    n = [int(r["spheres"]) for r in rows]
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.5))
    a1.plot(n, [float(r["median_ms"]) for r in rows], marker="o")
    a1.set_xscale("log")
    a1.set_yscale("log")
    a1.set_xlabel("random spheres")
    a1.set_ylabel("median render time (ms)")
    a1.set_title("render time, 1024x1024, tolerance 2/1024", fontsize=10)
    a1.grid(True, which="both", alpha=0.3)
    a2.plot(n, [float(r["bar_tests_per_pixel"]) for r in rows], marker="o", label="bar tests / pixel")
    a2.plot(n, [float(r["depth_steps_per_pixel"]) for r in rows], marker="s", label="depth steps / pixel")
    a2.plot(n, [float(r["mean_tape_length"]) for r in rows], marker="^", label="mean tape length")
    a2.set_xscale("log")
    a2.set_yscale("log")
    a2.set_xlabel("random spheres")
    a2.set_title("work per pixel and tape length", fontsize=10)
    a2.grid(True, which="both", alpha=0.3)
    a2.legend()
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)


def fmt_e(v):
    return "%.2e" % v


def summary(run, bounds, info):
    """The Results section as Markdown."""
    out = []
    m = run.get("machine", {})
    out.append("Run: %s, commit %s%s. Machine: %s, %s hardware threads; bench_render used %d threads, "
               "median of %d timed renders after one warm-up. `uptime` before the run: `%s`; "
               "after: `%s`. Other processes may have been running; times on a loaded 2-core machine vary by tens of per cent."
               % (info.get("date", "?"), info.get("commit", "?"), " (with uncommitted changes)" if info.get("dirty") else "",
                  m.get("cpu", "?"), m.get("hardware_threads", "?"), run["settings"]["threads"], run["settings"]["runs"],
                  info.get("uptime_before", m.get("loadavg_before", "?")), info.get("uptime_after", m.get("loadavg_after", "?"))))
    out.append("")
    out.append("### Benchmark scenes (1024x1024, tolerance 2/1024)")
    out.append("")
    out.append("Times are into a reused frame buffer (`render(scene, opt, fb, stats)`); *fresh ms* is the median with a new "
               "frame buffer per render (`render(scene, opt, stats)`).")
    out.append("")
    out.append("| scene | median ms | min ms | max ms | fresh ms | Mpix/s | bar tests/px | depth steps/px | hit px | mean err | p99 err | max err | missed | extra | grazing | sample | within tol |")
    out.append("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|:---:|")
    for s in run["scenes"]:
        e = s["depth_error"]
        out.append("| %s | %.2f | %.2f | %.2f | %.2f | %.1f | %.3f | %.3f | %d | %s | %s | %s | %d | %d | %d | %d | %s |" % (
            s["name"], s["median_ms"], s["min_ms"], s["max_ms"], s["fresh_frame_buffer"]["median_ms"], s["throughput_mpix_per_s"], s["bar_tests_per_pixel"],
            s["depth_steps_per_pixel"], s["stats"]["hit_pixels"], fmt_e(e["mean"]), fmt_e(e["p99"]), fmt_e(e["max"]),
            e["missed"], e["extra"], e["grazing_missed"] + e["grazing_extra"], e["sample_pixels"],
            "yes" if e["within_tolerance"] else "**NO**"))
    ef = run.get("empty_frame")
    if ef:
        out.append("| (empty frame: one sphere out of view) | %.2f | %.2f | %.2f | %.2f | | | | | | | | | | | | |"
                   % (ef["median_ms"], ef["min_ms"], ef["max_ms"], ef["fresh_frame_buffer"]["median_ms"]))
    out.append("")
    out.append("Exact references:")
    out.append("")
    for s in run["scenes"]:
        out.append("- %s: %s (%d pixels, %.1f s)." % (s["name"], s["exact_method"], s["depth_error"]["sample_pixels"],
                                                      s["exact_seconds"]))
    out.append("")
    r = run.get("perspective_over_orthographic", {})
    cams = {s["name"]: s["camera"] for s in run["scenes"]}
    pc = cams.get("sphere_perspective", {})
    pairs = run.get("perspective_over_orthographic_pairs")
    if pairs:
        out.append("Perspective / orthographic time, all AOVs shaded (eye at distance 4 looking at the origin, fov %.3f deg, near %g, "
                   "far %g; target <= 1.5), the median of %d pairs' ratios from renders that alternate between the two views: "
                   "sphere **%.2fx**, tanglecube **%.2fx** (the two views' separate blocks of runs in the table give %.2fx and %.2fx)."
                   % (pc.get("fov", float("nan")), pc.get("near", float("nan")), pc.get("far", float("nan")),
                      len(pairs["sphere"]["ratios"]), r.get("sphere", float("nan")), r.get("tanglecube", float("nan")),
                      pairs["sphere"]["ratio_of_separate_blocks"], pairs["tanglecube"]["ratio_of_separate_blocks"]))
    else:
        out.append("Perspective / orthographic median time (eye at distance 4 looking at the origin, fov %.3f deg, near %g, far %g; "
                   "target <= 1.5): sphere **%.2fx**, tanglecube **%.2fx**."
                   % (pc.get("fov", float("nan")), pc.get("near", float("nan")), pc.get("far", float("nan")),
                      r.get("sphere", float("nan")), r.get("tanglecube", float("nan"))))
    out.append("")
    ms = {s["name"]: s["median_ms"] for s in run["scenes"]}
    out.append("### Side by side (ms, 1024x1024 with 1024 depth levels; peers quoted from the issue, not run here)")
    out.append("")
    out.append("| | sphere | tanglecube |")
    out.append("|---|---:|---:|")
    fresh = {s["name"]: s["fresh_frame_buffer"]["median_ms"] for s in run["scenes"]}
    out.append("| **barcast, measured here (median, reused frame buffer)** | **%.2f** | **%.2f** |" % (ms["sphere"], ms["tanglecube"]))
    out.append("| barcast, measured here (median, new frame buffer per render) | %.2f | %.2f |"
               % (fresh["sphere"], fresh["tanglecube"]))
    zn = {s["name"]: s["depth_and_normals_only"]["median_ms"] for s in run["scenes"] if "depth_and_normals_only" in s}
    if "sphere" in zn and "tanglecube" in zn:
        out.append("| barcast, measured here, Z and N only, no shading (what the libfive figure makes) | %.2f | %.2f |"
                   % (zn["sphere"], zn["tanglecube"]))
    for p in run.get("peers_quoted", []):
        def v(x):
            return "-" if x is None else "%g" % x
        who = p["who"]
        label = "target (from the issue)" if who == "target" else who + " (quoted from the issue)"
        cmp = "<= " if who == "target" else ""
        out.append("| %s | %s%s | %s%s |" % (label, cmp, v(p["sphere_ms"]), cmp if p["tanglecube_ms"] is not None else "",
                                             v(p["tanglecube_ms"])))
    out.append("")
    if run.get("tolerance_sweep"):
        out.append("### Tolerance sweep (orthographic, median of %d runs)" % run["settings"]["sweep_runs"])
        out.append("")
        out.append("| scene | tolerance | median ms | bar tests/px | depth steps/px | mean err | max err | within tol |")
        out.append("|---|---:|---:|---:|---:|---:|---:|:---:|")
        for s in run["tolerance_sweep"]:
            e = s["depth_error"]
            out.append("| %s | %s | %.2f | %.3f | %.3f | %s | %s | %s |" % (
                s["scene"], tol_label(s["tolerance"]), s["median_ms"], s["bar_tests_per_pixel"], s["depth_steps_per_pixel"],
                fmt_e(e["mean"]), fmt_e(e["max"]), "yes" if e["within_tolerance"] else "**NO**"))
        out.append("")
        out.append("![time vs error](results/time_vs_error.png)")
        out.append("")
    if run.get("scaling"):
        out.append("### Scaling (n random spheres, tolerance 2/1024, median of %d runs)" % run["settings"]["runs"])
        out.append("")
        out.append("| spheres | median ms | bar tests/px | depth steps/px | mean tape length | hit px |")
        out.append("|---:|---:|---:|---:|---:|---:|")
        for s in run["scaling"]:
            out.append("| %d | %.2f | %.3f | %.3f | %.2f | %d |" % (s["spheres"], s["median_ms"], s["bar_tests_per_pixel"],
                                                                   s["depth_steps_per_pixel"], s["mean_tape_length"],
                                                                   s["stats"]["hit_pixels"]))
        out.append("")
        out.append("![scaling](results/scaling.png)")
        out.append("")
    if bounds:
        out.append("### Bound micro benchmarks (bench_bounds, ns per call)")
        out.append("")
        out.append("| benchmark | ns per call |")
        out.append("|---|---:|")
        for b in bounds.get("benchmarks", []):
            if b.get("run_type", "iteration") != "iteration":
                continue
            unit = {"ns": 1, "us": 1e3, "ms": 1e6}.get(b.get("time_unit", "ns"), 1)
            out.append("| %s | %.1f |" % (b["name"], b["cpu_time"] * unit))
        out.append("")
    out.append("Total bench_render wall time: %.0f s." % run.get("wall_seconds", float("nan")))
    return "\n".join(out) + "\n"


def splice(readme, text):
    with open(readme) as f:
        doc = f.read()
    a, b = doc.find(BEGIN), doc.find(END)
    if a < 0 or b < a:
        sys.exit("plot.py: %s has no %s ... %s markers" % (readme, BEGIN, END))
    doc = doc[: a + len(BEGIN)] + "\n" + text + doc[b:]
    with open(readme, "w") as f:
        f.write(doc)


def load_json(path):
    if path and os.path.exists(path):
        with open(path) as f:
            return json.load(f)
    return None


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sweep-csv", default=os.path.join(RESULTS, "sweep.csv"))
    ap.add_argument("--scaling-csv", default=os.path.join(RESULTS, "scaling.csv"))
    ap.add_argument("--json", default=os.path.join(RESULTS, "bench_render.json"))
    ap.add_argument("--bounds-json", default=os.path.join(RESULTS, "bench_bounds.json"))
    ap.add_argument("--run-info", default=os.path.join(RESULTS, "run_info.json"))
    ap.add_argument("--out-dir", default=RESULTS)
    ap.add_argument("--readme", help="splice the Results section into this file (between the markers)")
    a = ap.parse_args()
    os.makedirs(a.out_dir, exist_ok=True)
    plot_sweep(read_csv(a.sweep_csv), os.path.join(a.out_dir, "time_vs_error.png"))
    plot_scaling(read_csv(a.scaling_csv), os.path.join(a.out_dir, "scaling.png"))
    print("wrote", os.path.join(a.out_dir, "time_vs_error.png"), "and", os.path.join(a.out_dir, "scaling.png"))
    run = load_json(a.json)
    if run:
        text = summary(run, load_json(a.bounds_json), load_json(a.run_info) or {})
        md = os.path.join(a.out_dir, "results.md")
        with open(md, "w") as f:
            f.write(text)
        print("wrote", md)
        if a.readme:
            splice(a.readme, text)
            print("updated the Results section of", a.readme)
    return 0


if __name__ == "__main__":
    sys.exit(main())
