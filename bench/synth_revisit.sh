#!/usr/bin/env bash
# Synthetic revisit ablation (issue 11): `voom synth --preset revisit` over several seeds,
# plain and starved (--texture-loss), through bench/real_table.sh, then the ablation table
# over seeds (median, min-max of the per-seed ATE RMSE). Not part of the tests.
#
#   bench/synth_revisit.sh [--seeds 1,2,3,4,5] [--modes points,odometry,mapping,A,full]
#                          [--frames N] [--kinds plain,starved] [--readout S] [--with-real] [--out DIR]
#                          [--perturb K=V1,V2,...] [--table-only] [-- voom run args]
#
# Sequences go to OUT/seq/revisit_sN and OUT/seq/revisit_starved_sN (kept when present, so
# a second call only reruns the bench; with --readout S, rolling-shutter sequences (voom synth
# --readout S, named ..._roS) that exercise the shear code with the objects); the runs to OUT/runs (real_table.sh's layout, one
# run per sequence and mode, or one per value of --perturb, e.g.
# ORBextractor.nFeatures=900,950,1000,1050,1100,1150: single runs are chaotic). --with-real adds the real sequences of
# $VOOM_DATA_DIR (otherwise they are skipped). Prints and writes OUT/revisit_table.md:
# per kind and mode the ATE RMSE (all frames, voom eval) and the revisit error (RMSE of the
# positions of t >= 21 s, back on phase A's loop, with the estimate aligned on phase A's
# frames t < 4 s only: the drift the revisit leaves), median (min-max) over the seeds.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VOOM="${VOOM:-$ROOT/build/voom}"
SEEDS="1,2,3,4,5"
MODES="points,odometry,mapping,A,full"
KINDS="plain,starved"
FRAMES=""
READOUT=""
WITH_REAL=0
TABLE_ONLY=0
OUT=""
PERTURB="none"
EXTRA=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    --seeds) SEEDS="$2"; shift 2 ;;
    --modes) MODES="$2"; shift 2 ;;
    --kinds) KINDS="$2"; shift 2 ;;
    --frames) FRAMES="$2"; shift 2 ;;
    --readout) READOUT="$2"; shift 2 ;;
    --with-real) WITH_REAL=1; shift ;;
    --table-only) TABLE_ONLY=1; shift ;;
    --out) OUT="$2"; shift 2 ;;
    --perturb) PERTURB="$2"; shift 2 ;;
    -h|--help) sed -n '2,18p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    --) shift; EXTRA=("$@"); break ;;
    *) echo "synth_revisit: unknown option $1" >&2; exit 2 ;;
  esac
done
[[ -n "$OUT" ]] || OUT="$(mktemp -d /tmp/voom_revisit.XXXXXX)"
mkdir -p "$OUT/seq"

if [[ $TABLE_ONLY -eq 0 ]]; then
  SEQS=()
  IFS=',' read -r -a SEED_LIST <<<"$SEEDS"
  IFS=',' read -r -a KIND_LIST <<<"$KINDS"
  for kind in "${KIND_LIST[@]}"; do
    for seed in "${SEED_LIST[@]}"; do
      case "$kind" in
        plain) name="revisit_s$seed"; flags=() ;;
        starved) name="revisit_starved_s$seed"; flags=(--texture-loss) ;;
        *) echo "synth_revisit: unknown kind $kind (plain, starved)" >&2; exit 2 ;;
      esac
      if [[ -n "$READOUT" ]]; then
        name="${name}_ro$READOUT"
        flags+=(--readout "$READOUT")
      fi
      dir="$OUT/seq/$name"
      if [[ ! -f "$dir/associations.txt" ]]; then
        frames=()
        [[ -n "$FRAMES" ]] && frames=(--frames "$FRAMES")
        "$VOOM" synth --out "$dir" --preset revisit --seed "$seed" "${flags[@]}" "${frames[@]}" >/dev/null 2>"$OUT/seq/$name.log"
      fi
      SEQS+=("$dir")
    done
  done
  data=/nonexistent
  [[ $WITH_REAL -eq 1 ]] && data="${VOOM_DATA_DIR:-$ROOT/../shared/data}"
  extra=()
  [[ ${#EXTRA[@]} -gt 0 ]] && extra=(-- "${EXTRA[@]}")
  VOOM_DATA_DIR="$data" "$ROOT/bench/real_table.sh" --modes "$MODES" --perturb "$PERTURB" --out "$OUT/runs" \
    "${SEQS[@]}" "${extra[@]}" >/dev/null
fi

# numpy for the revisit error (Debian's python3-numpy; /usr/bin/python3 has it).
PY3=python3
python3 -c "import numpy" 2>/dev/null || PY3=/usr/bin/python3
"$PY3" - "$OUT" <<'PY'
import glob, json, os, re, statistics, sys
out = sys.argv[1]
rows = [json.load(open(f)) for f in sorted(glob.glob(os.path.join(out, "runs", "*", "result.json")))]

def revisit_error(r):
    """RMSE (m) of the camera positions of phase C's end (t >= 21 s, back on phase A's loop) once the
    estimate is aligned to the ground truth on phase A (t < 4 s) alone: how far from where it was
    the camera believes it is when it comes back (drift left after the revisit). None if unknown."""
    try:
        import numpy as np
    except ImportError:
        return None
    def load(path):
        d = {}
        for line in open(path):
            if line.startswith("#") or not line.strip():
                continue
            v = [float(x) for x in line.split()]
            d[round(v[0], 4)] = v[1:4]
        return d
    gt_path = os.path.join(out, "seq", r["sequence"], "groundtruth.txt")
    est_path = os.path.join(out, "runs", f"{r['sequence']}__{r['mode']}__{r['perturbation']}", "run", "trajectory.txt")
    if r["status"] != 0 or not os.path.exists(gt_path) or not os.path.exists(est_path):
        return None
    gt, est = load(gt_path), load(est_path)
    ts = sorted(set(gt) & set(est))
    if not ts:
        return None
    t0 = min(gt)
    a = [t for t in ts if t - t0 < 4.0]
    c = [t for t in ts if t - t0 >= 21.0]
    if len(a) < 10 or not c:
        return None
    G, E = np.array([gt[t] for t in a]), np.array([est[t] for t in a])
    mg, me = G.mean(0), E.mean(0)
    u, _, vt = np.linalg.svd((E - me).T @ (G - mg))
    d = np.eye(3)
    d[2, 2] = np.sign(np.linalg.det(vt.T @ u.T))
    rot = vt.T @ d @ u.T
    Gc, Ec = np.array([gt[t] for t in c]), np.array([est[t] for t in c])
    err = np.linalg.norm((rot @ (Ec - me).T).T + mg - Gc, axis=1)
    return float(np.sqrt((err ** 2).mean()))

for r in rows:
    r["revisit_error"] = revisit_error(r)
order = ["points", "off", "odometry", "mapping", "A", "full", "default"]
label = {"points": "points only", "odometry": "O", "mapping": "M", "A": "A", "full": "F", "off": "off",
         "default": "default"}
groups = {}
for r in rows:
    m = re.match(r"(revisit(?:_starved)?)_s(\d+)(_ro[0-9.]+)?$", r["sequence"])
    kind = m.group(1) + (m.group(3) or "") if m else r["sequence"]
    groups.setdefault(kind, {}).setdefault(r["mode"], []).append(r)
lines = []
for kind in sorted(groups):
    modes = [m for m in order if m in groups[kind]]
    lines += [f"**{kind}** (ATE RMSE m, median (min-max) over {max(len(v) for v in groups[kind].values())} runs; "
              "lost frames max; object-guided matches and their median age in keyframes, median over runs):", "",
              "| | " + " | ".join(label[m] for m in modes) + " |", "|---" * (len(modes) + 1) + "|"]
    med = {}
    cells, lost, ages, ratio, rev, rev_ratio, rev_med = [], [], [], [], [], [], {}
    for m in modes:
        ok = [r for r in groups[kind][m] if r["status"] == 0]
        ate = [r["ate_rmse"] for r in ok]
        med[m] = statistics.median(ate) if ate else None
        failed = len(groups[kind][m]) - len(ok)
        cells.append((f"{med[m]:.4f} ({min(ate):.4f}-{max(ate):.4f})" if ate else "-") +
                     (f", {failed} failed" if failed else ""))
        lost.append(str(max((r["lost"] for r in ok), default=0)))
        e = [r["revisit_error"] for r in ok if r.get("revisit_error") is not None]
        rev_med[m] = statistics.median(e) if e else None
        rev.append(f"{rev_med[m]:.4f} ({min(e):.4f}-{max(e):.4f})" if e else "-")
        g = [r["guided"] for r in ok if r.get("guided", {}).get("matches")]
        ages.append(f"{statistics.median(x['matches'] for x in g):.0f} / "
                    f"{statistics.median(x['median_age_keyframes'] for x in g):.0f}" if g else "-")
    for m in modes:
        ratio.append(f"{med[m] / med['points']:.2f}" if med.get(m) and med.get("points") else "-")
        rev_ratio.append(f"{rev_med[m] / rev_med['points']:.2f}" if rev_med.get(m) and rev_med.get("points") else "-")
    lines += ["| ATE | " + " | ".join(cells) + " |", "| / points only | " + " | ".join(ratio) + " |",
              "| revisit error | " + " | ".join(rev) + " |", "| / points only | " + " | ".join(rev_ratio) + " |",
              "| lost (max) | " + " | ".join(lost) + " |", "| guided matches / age | " + " | ".join(ages) + " |", ""]
    seqs = sorted({r["sequence"] for v in groups[kind].values() for r in v})
    lines += ["Per sequence, ATE RMSE / revisit error (m), median over the perturbations:", "",
              "| sequence | " + " | ".join(label[m] for m in modes) + " |", "|---" * (len(modes) + 1) + "|"]
    for s in seqs:
        row = []
        for m in modes:
            # Median over the perturbations (one run without --perturb).
            r = [x for x in groups[kind][m] if x["sequence"] == s and x["status"] == 0]
            e = [x["revisit_error"] for x in r if x.get("revisit_error") is not None]
            lost_runs = max((x["lost"] for x in r), default=0)
            row.append(f"{statistics.median(x['ate_rmse'] for x in r):.4f}" +
                       (f" / {statistics.median(e):.4f}" if e else "") +
                       (f" ({lost_runs} lost)" if lost_runs else "") if r else "fail")
        lines.append(f"| {s} | " + " | ".join(row) + " |")
    lines.append("")
text = "\n".join(lines)
open(os.path.join(out, "revisit_table.md"), "w").write(text + "\n")
print(f"voom synthetic revisit table ({len(rows)} runs, outputs in {out})")
print(text)
PY
