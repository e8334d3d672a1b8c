#!/usr/bin/env bash
# Perturbation bench of `voom run` on real (and any given) sequences; not part of the tests.
#
#   bench/real_table.sh [options] [SEQUENCE_DIR...] [-- voom run args for every job]
#
# Sequences: every folder of $VOOM_DATA_DIR (default ../shared/data) that has
# associations.txt and groundtruth.txt, plus the folders given. For each sequence, mode
# and perturbation one job runs `voom run` and `voom eval` (bench/real_job.sh); the job
# list is written to OUT/jobs.txt and run through GNU parallel, so the same list runs on
# several machines (--parallel "--sshlogin ...") or as a Slurm array (--jobs-only, then
# line $SLURM_ARRAY_TASK_ID of OUT/jobs.txt per task). Each job writes OUT/<job>/result.json;
# the table is made from them (OUT/results.csv, OUT/table.md), also later with --table-only.
#
# Options:
#   --modes LIST       comma-separated, from: default (voom run as it is), points (--detections
#                      none), off, odometry, mapping, full (--objects ...; full = DA4 + M2),
#                      A (objects full with DA1 + M1, the OA-SLAM association). Default: default.
#                      Object modes are skipped on sequences without detections.json.
#   --perturb K=V1,V2  a perturbation set: one run per value of config key K, all else at its
#                      default; repeat for several keys (the runs add up). Default:
#                      ORBextractor.nFeatures=900,950,1000,1050,1100,1150. "--perturb none": one
#                      run per sequence and mode with the camera file as it is.
#   --subsample LIST   also run every sequence at a lower frame rate: for each N of the comma-
#                      separated LIST and each phase p < N, the sequence of every Nth frame from
#                      frame p (OUT/sequences/NAME_everyN_fromP, paths into the original; its
#                      ground truth and detections). Sudden turns are N times larger per frame.
#   --there-and-back   also run every sequence there and back, a real-image revisit: every 2nd
#                      frame from frame p forwards, then every 2nd frame from the other phase
#                      backwards (OUT/sequences/NAME_there_and_back_fromP, p = 0, 1), so the
#                      return leg sees the outward leg's views again after its drift, in other
#                      images. Evenly spaced new timestamps; ground truth and detections follow
#                      the images. Its camera.yaml sets Tracking.rollingShutterReadout: 0, because
#                      a reversed image keeps the shear of its original motion (README).
#   --ping-pong N      also run every sequence back and forth at the full frame rate, N legs
#                      (N >= 2; round trips, every frame once per leg, OUT/sequences/
#                      NAME_ping_pongN): each return leg sees the images of the leg before,
#                      reversed, after the drift of every leg before it. Camera as for
#                      --there-and-back (no rolling-shutter model).
#   --jobs N           parallel jobs (default: number of cores). Runs are deterministic (lockstep
#                      threads), so ATE does not depend on N; the timings do (shared cores).
#   --parallel ARGS    extra GNU parallel arguments (e.g. "--sshlogin 4/host1,4/host2").
#   --out DIR          output folder (default: a new /tmp/voom_real.XXXXXX).
#   --jobs-only        write OUT/jobs.txt and stop.   --table-only  only make the table of OUT.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VOOM="${VOOM:-$ROOT/build/voom}"
DATA="${VOOM_DATA_DIR:-$ROOT/../shared/data}"
MODES="default"
PERTURB=()
JOBS="$(nproc)"
PARALLEL_ARGS=""
OUT=""
JOBS_ONLY=0
SUBSAMPLE=""
TABLE_ONLY=0
THERE_AND_BACK=0
PING_PONG=0
SEQS=()
EXTRA=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    --modes) MODES="$2"; shift 2 ;;
    --perturb) PERTURB+=("$2"); shift 2 ;;
    --jobs) JOBS="$2"; shift 2 ;;
    --subsample) SUBSAMPLE="$2"; shift 2 ;;
    --there-and-back) THERE_AND_BACK=1; shift ;;
    --ping-pong) PING_PONG="$2"; shift 2 ;;
    --parallel) PARALLEL_ARGS="$2"; shift 2 ;;
    --out) OUT="$2"; shift 2 ;;
    --jobs-only) JOBS_ONLY=1; shift ;;
    --table-only) TABLE_ONLY=1; shift ;;
    -h|--help) sed -n '2,43p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    --) shift; EXTRA=("$@"); break ;;
    -*) echo "real_table: unknown option $1" >&2; exit 2 ;;
    *) SEQS+=("$1"); shift ;;
  esac
done
[[ ${#PERTURB[@]} -gt 0 ]] || PERTURB=("ORBextractor.nFeatures=900,950,1000,1050,1100,1150")
[[ -n "$OUT" ]] || OUT="$(mktemp -d /tmp/voom_real.XXXXXX)"
mkdir -p "$OUT"

make_table() {
  python3 - "$OUT" "$VOOM" <<'PY'
import csv, glob, json, os, statistics, subprocess, sys
out, voom = sys.argv[1], sys.argv[2]
rows = [json.load(open(f)) for f in sorted(glob.glob(os.path.join(out, "*", "result.json")))]
if not rows:
    sys.exit("real_table: no results in " + out)
fields = ["sequence", "mode", "perturbation", "status", "ate_rmse", "lost", "frames", "keyframes", "map_points",
          "objects", "tracking_median_ms", "tracking_p90_ms", "wall_s", "user_s", "real_time_factor", "peak_rss_mb",
          "args"]
with open(os.path.join(out, "results.csv"), "w", newline="") as f:
    w = csv.DictWriter(f, fieldnames=fields, extrasaction="ignore")
    w.writeheader()
    for r in rows:
        w.writerow(r)
order = ["points", "off", "odometry", "mapping", "A", "full", "default"]
groups = {}
for r in rows:
    groups.setdefault((r["sequence"], r["mode"]), []).append(r)
lines = ["| sequence | mode | runs | ATE median m | min | max | max/median | lost (max) | keyframes (median) "
         "| tracking median ms | user s (median) | failed |", "|---" * 12 + "|"]
for (seq, mode) in sorted(groups, key=lambda k: (k[0], order.index(k[1]) if k[1] in order else 99)):
    g = groups[(seq, mode)]
    ok = [r for r in g if r["status"] == 0]
    failed = len(g) - len(ok)
    if not ok:
        lines.append(f"| {seq} | {mode} | {len(g)} | - | - | - | - | - | - | - | - | {failed} |")
        continue
    ate = [r["ate_rmse"] for r in ok]
    med = statistics.median(ate)
    lines.append(f"| {seq} | {mode} | {len(g)} | {med:.4f} | {min(ate):.4f} | {max(ate):.4f} | {max(ate) / med:.2f} "
                 f"| {max(r['lost'] for r in ok)} | {statistics.median(r['keyframes'] for r in ok):.0f} "
                 f"| {statistics.median(r['tracking_median_ms'] for r in ok):.1f} "
                 f"| {statistics.median(r['user_s'] for r in ok):.1f} | {failed} |")
modes = [m for m in order if any(k[1] == m for k in groups)] + sorted({k[1] for k in groups} - set(order))
seqs = sorted({k[0] for k in groups})
if len(modes) > 1:
    lines += ["", "ATE RMSE m, median (min-max) over the perturbation set:", "",
              "| sequence | " + " | ".join(modes) + " |", "|---" * (len(modes) + 1) + "|"]
    for seq in seqs:
        cells = []
        for m in modes:
            ok = [r["ate_rmse"] for r in groups.get((seq, m), []) if r["status"] == 0]
            cells.append(f"{statistics.median(ok):.4f} ({min(ok):.4f}-{max(ok):.4f})" if ok else "-")
        lines.append(f"| {seq} | " + " | ".join(cells) + " |")
# The error the runs of one set share (voom eval with every run's trajectory): when it is most
# of each run's ATE, the perturbations barely move the error and a change that helps every run
# alike shows in the shared part, one that steadies the runs in the own part.
shared = ["", "Error shared by the runs of each set (`voom eval --estimate RUN...`: shared = the runs' mean "
          "residual, own = each run's deviation from it; ATE^2 ~ shared^2 + own^2):", "",
          "| sequence | mode | runs | ATE median m | shared m | own m |", "|---" * 6 + "|"]
for (seq, mode) in sorted(groups, key=lambda k: (k[0], order.index(k[1]) if k[1] in order else 99)):
    ok = [r for r in groups[(seq, mode)] if r["status"] == 0 and r.get("sequence_dir")]
    runs = [os.path.join(out, f"{seq}__{mode}__{r['perturbation']}", "run", "trajectory.txt") for r in ok]
    runs = [t for t in runs if os.path.isfile(t)]
    if len(runs) < 2:
        continue
    gt = os.path.join(ok[0]["sequence_dir"], "groundtruth.txt")
    p = subprocess.run([voom, "eval", "--groundtruth", gt, "--estimate", *runs, "--no-rpe", "--json"],
                       capture_output=True, text=True)
    if p.returncode != 0:
        shared.append(f"| {seq} | {mode} | {len(runs)} | - | - | - |")
        continue
    s = json.loads(p.stdout)["shared"]
    shared.append(f"| {seq} | {mode} | {len(runs)} | {statistics.median(s['run_rmse']):.4f} "
                  f"| {s['shared_rmse']:.4f} | {s['own_rmse']:.4f} |")
if len(shared) > 5:
    lines += shared
detail = ["", "Per run (ATE m):", ""]
def natural(label):
    k, _, v = label.partition("=")
    try:
        return (k, float(v), "")
    except ValueError:
        return (k, 0.0, v)
perts = sorted({r["perturbation"] for r in rows}, key=natural)
detail += ["| sequence | mode | " + " | ".join(perts) + " |", "|---" * (len(perts) + 2) + "|"]
for (seq, mode) in sorted(groups, key=lambda k: (k[0], order.index(k[1]) if k[1] in order else 99)):
    by = {r["perturbation"]: r for r in groups[(seq, mode)]}
    cells = [(f"{by[p]['ate_rmse']:.4f}" if by[p]["status"] == 0 else "fail") if p in by else "" for p in perts]
    detail.append(f"| {seq} | {mode} | " + " | ".join(cells) + " |")
text = "\n".join(lines + detail)
open(os.path.join(out, "table.md"), "w").write(text + "\n")
print(f"voom real table ({len(rows)} runs, outputs in {out})")
print(text)
PY
}

if [[ $TABLE_ONLY -eq 1 ]]; then make_table; exit 0; fi
[[ -x "$VOOM" ]] || { echo "real_table: $VOOM not built (cmake --build build)" >&2; exit 1; }
command -v parallel >/dev/null || { echo "real_table: GNU parallel missing (scripts/install-deps.sh)" >&2; exit 1; }

if [[ -d "$DATA" ]]; then
  for d in "$DATA"/*/; do
    [[ -f "$d/associations.txt" && -f "$d/groundtruth.txt" ]] && SEQS+=("${d%/}")
  done
fi
[[ ${#SEQS[@]} -gt 0 ]] || { echo "real_table: no sequences (none in $DATA, none given)" >&2; exit 1; }
# Derived sequences (--subsample, --there-and-back, --ping-pong) are made from the original sequences only.
ORIGINALS=("${SEQS[@]}")
if [[ -n "$SUBSAMPLE" ]]; then
  IFS=',' read -r -a STEPS <<<"$SUBSAMPLE"
  for seq in "${ORIGINALS[@]}"; do
    seq="$(cd "$seq" && pwd -P)"
    for step in "${STEPS[@]}"; do
      [[ "$step" =~ ^[1-9][0-9]*$ && "$step" -ge 2 ]] || { echo "real_table: --subsample takes steps >= 2, not '$step'" >&2; exit 2; }
      for ((phase = 0; phase < step; phase++)); do
        sub="$OUT/sequences/$(basename "$seq")_every${step}_from${phase}"
        mkdir -p "$sub"
        cp "$seq/camera.yaml" "$seq/groundtruth.txt" "$sub/"
        [[ -f "$seq/detections.json" ]] && ln -sf "$seq/detections.json" "$sub/detections.json"
        awk -v step="$step" -v phase="$phase" -v dir="$seq" '
          /^#/ || NF < 4 { next }
          { if (n++ % step != phase) next
            rgb = ($2 ~ /^\//) ? $2 : dir "/" $2; depth = ($4 ~ /^\//) ? $4 : dir "/" $4
            print $1, rgb, $3, depth }' "$seq/associations.txt" >"$sub/associations.txt"
        SEQS+=("$sub")
      done
    done
  done
fi

if [[ $THERE_AND_BACK -eq 1 ]]; then
  for seq in "${ORIGINALS[@]}"; do
    seq="$(cd "$seq" && pwd -P)"
    for phase in 0 1; do
      sub="$OUT/sequences/$(basename "$seq")_there_and_back_from${phase}"
      python3 "$ROOT/bench/there_and_back.py" "$seq" "$sub" "$phase" || exit 1
      SEQS+=("$sub")
    done
  done
fi

if [[ "$PING_PONG" != 0 ]]; then
  [[ "$PING_PONG" =~ ^[0-9]+$ && "$PING_PONG" -ge 2 ]] || { echo "real_table: --ping-pong takes N >= 2 legs, not '$PING_PONG'" >&2; exit 2; }
  for seq in "${ORIGINALS[@]}"; do
    seq="$(cd "$seq" && pwd -P)"
    sub="$OUT/sequences/$(basename "$seq")_ping_pong${PING_PONG}"
    python3 "$ROOT/bench/there_and_back.py" "$seq" "$sub" 0 --legs "$PING_PONG" --step 1 || exit 1
    SEQS+=("$sub")
  done
fi

mode_args() {
  case "$1" in
    default) echo "" ;;
    points) echo "--detections none" ;;
    off|odometry|mapping) echo "--objects $1" ;;
    full) echo "--objects full --association da4 --observation m2" ;;
    A) echo "--objects full --association da1 --observation m1" ;;
    *) echo "real_table: unknown mode $1" >&2; exit 2 ;;
  esac
}

quote() { printf '%q ' "$@"; }
EXTRA_Q=""
[[ ${#EXTRA[@]} -gt 0 ]] && EXTRA_Q="$(quote "${EXTRA[@]}")"
JOBFILE="$OUT/jobs.txt"
: >"$JOBFILE"
IFS=',' read -r -a MODE_LIST <<<"$MODES"
declare -A SEEN=()
for seq in "${SEQS[@]}"; do
  seq="$(cd "$seq" && pwd -P)"
  [[ -z "${SEEN[$seq]:-}" ]] || continue  # a folder given that is also in the data folder: once
  SEEN[$seq]=1
  name="$(basename "$seq")"
  for mode in "${MODE_LIST[@]}"; do
    margs="$(mode_args "$mode")"
    if [[ "$mode" != default && "$mode" != points && ! -f "$seq/detections.json" ]]; then continue; fi
    for spec in "${PERTURB[@]}"; do
      if [[ "$spec" == none ]]; then
        echo "$(quote bash "$ROOT/bench/real_job.sh" "$VOOM" "$seq" "$OUT/${name}__${mode}__none" "$name" "$mode" \
          "none") $margs $EXTRA_Q" >>"$JOBFILE"
        continue
      fi
      key="${spec%%=*}"
      IFS=',' read -r -a values <<<"${spec#*=}"
      for v in "${values[@]}"; do
        label="${key##*.}=$v"
        echo "$(quote bash "$ROOT/bench/real_job.sh" "$VOOM" "$seq" "$OUT/${name}__${mode}__${label}" "$name" \
          "$mode" "$label") $margs --set $(quote "$key=$v") $EXTRA_Q" >>"$JOBFILE"
      done
    done
  done
done
echo "real_table: $(wc -l <"$JOBFILE") jobs in $JOBFILE"
if [[ $JOBS_ONLY -eq 1 ]]; then exit 0; fi
# A failed run is reported in the table (status), it does not stop the others.
# shellcheck disable=SC2086
parallel --jobs "$JOBS" --joblog "$OUT/joblog.txt" $PARALLEL_ARGS <"$JOBFILE" >/dev/null 2>&1 || true
make_table
