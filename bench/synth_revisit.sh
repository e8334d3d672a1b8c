#!/usr/bin/env bash
# Synthetic revisit ablation (issue 11): `voom synth --preset revisit` over several seeds,
# plain and starved (--texture-loss), through bench/real_table.sh, then the ablation table
# over seeds (median, min-max of the per-seed ATE RMSE). Not part of the tests.
#
#   bench/synth_revisit.sh [--seeds 1,2,3,4,5] [--modes points,odometry,mapping,A,full]
#                          [--frames N] [--kinds plain,starved] [--with-real] [--out DIR]
#                          [--table-only] [-- voom run args]
#
# Sequences go to OUT/seq/revisit_sN and OUT/seq/revisit_starved_sN (kept when present, so
# a second call only reruns the bench); the runs to OUT/runs (real_table.sh's layout, one
# run per sequence and mode, --perturb none). --with-real adds the real sequences of
# $VOOM_DATA_DIR (otherwise they are skipped). Prints and writes OUT/revisit_table.md.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VOOM="${VOOM:-$ROOT/build/voom}"
SEEDS="1,2,3,4,5"
MODES="points,odometry,mapping,A,full"
KINDS="plain,starved"
FRAMES=""
WITH_REAL=0
TABLE_ONLY=0
OUT=""
EXTRA=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    --seeds) SEEDS="$2"; shift 2 ;;
    --modes) MODES="$2"; shift 2 ;;
    --kinds) KINDS="$2"; shift 2 ;;
    --frames) FRAMES="$2"; shift 2 ;;
    --with-real) WITH_REAL=1; shift ;;
    --table-only) TABLE_ONLY=1; shift ;;
    --out) OUT="$2"; shift 2 ;;
    -h|--help) sed -n '2,14p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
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
  VOOM_DATA_DIR="$data" "$ROOT/bench/real_table.sh" --modes "$MODES" --perturb none --out "$OUT/runs" \
    "${SEQS[@]}" "${extra[@]}" >/dev/null
fi

python3 - "$OUT" <<'PY'
import glob, json, os, re, statistics, sys
out = sys.argv[1]
rows = [json.load(open(f)) for f in sorted(glob.glob(os.path.join(out, "runs", "*", "result.json")))]
order = ["points", "off", "odometry", "mapping", "A", "full", "default"]
label = {"points": "points only", "odometry": "O", "mapping": "M", "A": "A", "full": "F", "off": "off",
         "default": "default"}
groups = {}
for r in rows:
    m = re.match(r"(revisit(?:_starved)?)_s(\d+)$", r["sequence"])
    kind = m.group(1) if m else r["sequence"]
    groups.setdefault(kind, {}).setdefault(r["mode"], []).append(r)
lines = []
for kind in sorted(groups):
    modes = [m for m in order if m in groups[kind]]
    lines += [f"**{kind}** (ATE RMSE m, median (min-max) over {max(len(v) for v in groups[kind].values())} runs; "
              "lost frames max; object-guided matches and their median age in keyframes, median over runs):", "",
              "| | " + " | ".join(label[m] for m in modes) + " |", "|---" * (len(modes) + 1) + "|"]
    med = {}
    cells, lost, ages, ratio = [], [], [], []
    for m in modes:
        ok = [r for r in groups[kind][m] if r["status"] == 0]
        ate = [r["ate_rmse"] for r in ok]
        med[m] = statistics.median(ate) if ate else None
        failed = len(groups[kind][m]) - len(ok)
        cells.append((f"{med[m]:.4f} ({min(ate):.4f}-{max(ate):.4f})" if ate else "-") +
                     (f", {failed} failed" if failed else ""))
        lost.append(str(max((r["lost"] for r in ok), default=0)))
        g = [r["guided"] for r in ok if r.get("guided", {}).get("matches")]
        ages.append(f"{statistics.median(x['matches'] for x in g):.0f} / "
                    f"{statistics.median(x['median_age_keyframes'] for x in g):.0f}" if g else "-")
    for m in modes:
        ratio.append(f"{med[m] / med['points']:.2f}" if med.get(m) and med.get("points") else "-")
    lines += ["| ATE | " + " | ".join(cells) + " |", "| / points only | " + " | ".join(ratio) + " |",
              "| lost (max) | " + " | ".join(lost) + " |", "| guided matches / age | " + " | ".join(ages) + " |", ""]
    seqs = sorted({r["sequence"] for v in groups[kind].values() for r in v})
    lines += ["| sequence | " + " | ".join(label[m] for m in modes) + " |", "|---" * (len(modes) + 1) + "|"]
    for s in seqs:
        row = []
        for m in modes:
            r = [x for x in groups[kind][m] if x["sequence"] == s]
            row.append(f"{r[0]['ate_rmse']:.4f}" + (f" ({r[0]['lost']} lost)" if r[0]["lost"] else "")
                       if r and r[0]["status"] == 0 else "fail")
        lines.append(f"| {s} | " + " | ".join(row) + " |")
    lines.append("")
text = "\n".join(lines)
open(os.path.join(out, "revisit_table.md"), "w").write(text + "\n")
print(f"voom synthetic revisit table ({len(rows)} runs, outputs in {out})")
print(text)
PY
