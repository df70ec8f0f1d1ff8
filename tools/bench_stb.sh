#!/usr/bin/env bash
# Issue-9 benchmark table: liboptv, our default pipeline, IPR and STB on time-resolved
# `openptv synth` sequences, scored by `openptv score`.
#
# Cases (CASES, "RIG:N" words): test_cavity's 4 cameras (rig "cavity", 1280 x 1024,
# refraction) at N = ppp x 733 911 px (the illuminated region, docs/ipr.md) for ppp 0.001,
# 0.004, 0.01, 0.05, and the generated 3-camera one-plane 256 x 256 rig (`--rig plane3`)
# with 300 and 1 200 particles. Per case one synth sequence (FRAMES frames, largest speed
# SPEED mm/frame, seed SEED, synth's default appearance, or with STYLE=realistic
# `openptv synth --realistic`: test_cavity's static backgrounds, per-camera focus, elliptic
# spots of log-normal brightness), then:
#   liboptv  tools/liboptv_reference.py (optv 0.3.2: highpass, targets, correspondences,
#            3D, tracking forward + backward), its backward/ results scored;
#   default  openptv run (the liboptv-equivalent pipeline), res/ scored;
#   ipr      openptv ipr on the first IPR_FRAMES frames (all when empty; rt_is only, no
#            links), scored on those frames;
#   stb      openptv stb, scored on all frames;
#   stb_long2  (not in the default METHODS) openptv stb --long-len 2;
#   stb_long2_s4  (not in the default METHODS) openptv stb --long-len 2 --search-px 4;
#   stb_dense  (not in the default METHODS) openptv stb --long-len 2 --search-px 4
#            --fit-degree 1 --residual-loops 6 (docs/stb.md, "dense settings").
#   stb_dense_p3, stb_dense_p5  (not in the default METHODS) the dense settings with
#            --passes 3 / --passes 5 (forward, backward-in-time, forward, ... STB passes,
#            each started from the previous pass's converged end; docs/stb.md).
# Rig "crop" (CASES "crop:N"): test_cavity's cameras and parameters with criteria.par's
# X_lay cut to -20..20 mm (the observation box 38 x 38 x 43 mm instead of 77 x 77 x 43,
# the same depth), illuminated region 199 847 px, so 0.05 ppp is N = 9 992: the dense case
# at a quarter of the cost.
# Per method: recall, ghost fraction, position RMS (mm), link precision / recall (from
# ptv_is), and wall and CPU (user + sys, all threads) seconds per frame of the whole
# command (/usr/bin/time). For STB also the mean wall per frame of the initialisation
# (full IPR) and of the converged frames (residual IPR), from its stb_frames.csv.
#
# Results are kept in WORK_DIR per case and method and reused by a later run with the same
# WORK_DIR (delete a method's score_*.json to redo it), so cases can be run one by one.
#
# usage: tools/bench_stb.sh [WORK_DIR]
# env:   CASES (default "cavity:734 cavity:2936 cavity:7339 cavity:36696 plane3:300
#        plane3:1200"), FRAMES (12), SPEED (0.3), SEED (1), METHODS ("liboptv default ipr
#        stb"), IPR_FRAMES (per case "N:frames" words; default "36696:2"),
#        PY (python with optv 0.3.2, default /work/venv-optv/bin/python), STYLE
#        (gaussian | realistic, default gaussian)
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
WORK=${1:-$(mktemp -d -t bench_stb.XXXXXX)}
mkdir -p "$WORK"
WORK=$(cd "$WORK" && pwd)
CASES=${CASES:-"cavity:734 cavity:2936 cavity:7339 cavity:36696 plane3:300 plane3:1200"}
FRAMES=${FRAMES:-12}
SPEED=${SPEED:-0.3}
SEED=${SEED:-1}
METHODS=${METHODS:-"liboptv default ipr stb"}
IPR_FRAMES=${IPR_FRAMES:-"36696:2"}
PY=${PY:-/work/venv-optv/bin/python}
STYLE=${STYLE:-gaussian}
style=()
[ "$STYLE" = realistic ] && style=(--realistic --background-from data/test_cavity)
FIRST=10000
LAST=$((FIRST + FRAMES - 1))

cargo build --release -q -p openptv-cli
BIN=$ROOT/target/release/openptv
TIME=/usr/bin/time

# runs a command under /usr/bin/time, writing "wall user sys" to $1
timed() { local f=$1; shift; "$TIME" -f "%e %U %S" -o "$f" "$@"; }

for c in $CASES; do
    rig=${c%%:*}; n=${c##*:}
    name=${rig}_$n
    exp=$WORK/$name/exp
    if [ ! -f "$exp/truth/synth.json" ]; then
        rm -rf "$WORK/$name"; mkdir -p "$WORK/$name"
        if [ "$rig" = cavity ]; then src=(--cameras data/test_cavity)
        elif [ "$rig" = crop ]; then
            # test_cavity with X_lay -20..20 mm (criteria.par's first and fourth lines)
            crop=$WORK/crop_cameras
            rm -rf "$crop"; mkdir -p "$crop"
            cp -r data/test_cavity/cal data/test_cavity/parameters "$crop/"
            sed -i '1s/.*/-20/; 4s/.*/20/' "$crop/parameters/criteria.par"
            src=(--cameras "$crop")
        else src=(--rig "$rig"); fi
        "$BIN" synth "$exp" --particles "$n" --frames "$FRAMES" --speed "$SPEED" \
            --seed "$SEED" "${src[@]}" "${style[@]}" > /dev/null
    fi
    for m in $METHODS; do
        d=$WORK/$name/$m
        [ -f "$WORK/$name/score_$m.json" ] && { echo "== $name $m: reusing" >&2; continue; }
        rm -rf "$d"; mkdir -p "$d"
        echo "== $name $m (load $(cut -d' ' -f1-3 /proc/loadavg))" >&2
        range=(--first "$FIRST" --last "$LAST")
        case $m in
        liboptv)
            timed "$d.time" "$PY" tools/liboptv_reference.py "$exp" "$d" > "$d.log" 2>&1
            res=$d/backward ;;
        default)
            timed "$d.time" "$BIN" run "$exp" --out "$d" > "$d.log" 2>&1
            res=$d/res ;;
        ipr)
            nf=$FRAMES
            for w in $IPR_FRAMES; do [ "${w%%:*}" = "$n" ] && nf=${w##*:}; done
            range=(--first "$FIRST" --last $((FIRST + nf - 1)))
            timed "$d.time" "$BIN" ipr "$exp" "${range[@]}" --out "$d" > "$d.log" 2>&1
            res=$d ;;
        stb)
            timed "$d.time" "$BIN" stb "$exp" --out "$d" > "$d.log" 2>&1
            res=$d ;;
        stb_long2)
            # STB with tracks predicted and shaken from 2 points on (--long-len 2)
            timed "$d.time" "$BIN" stb "$exp" --out "$d" --long-len 2 > "$d.log" 2>&1
            res=$d ;;
        stb_long2_s4)
            # and the first link searched within 4 px (the displacement is <= 2.3 px)
            timed "$d.time" "$BIN" stb "$exp" --out "$d" --long-len 2 --search-px 4 \
                > "$d.log" 2>&1
            res=$d ;;
        stb_dense)
            # and linear prediction, 6 residual IPR loops (docs/stb.md)
            timed "$d.time" "$BIN" stb "$exp" --out "$d" --long-len 2 --search-px 4 \
                --fit-degree 1 --residual-loops 6 > "$d.log" 2>&1
            res=$d ;;
        stb_dense_p3|stb_dense_p5)
            # the dense settings with 3 / 5 alternating passes
            timed "$d.time" "$BIN" stb "$exp" --out "$d" --long-len 2 --search-px 4 \
                --fit-degree 1 --residual-loops 6 --passes "${m##*_p}" > "$d.log" 2>&1
            res=$d ;;
        *) echo "unknown method $m" >&2; exit 2 ;;
        esac
        echo "${range[*]}" > "$d.range"
        cut -d' ' -f1-3 /proc/loadavg > "$d.load"
        # shellcheck disable=SC2046
        "$BIN" score "$exp" --results "$res" $(cat "$d.range") \
            --json "$WORK/$name/score_$m.json" > /dev/null
    done
done

echo
echo "== $FRAMES-frame $STYLE synth sequences, speed $SPEED mm/frame, seed $SEED; work dir $WORK"
python3 - "$WORK" "$CASES" "$METHODS" <<'PY'
import json, os, sys
work, cases, methods = sys.argv[1], sys.argv[2].split(), sys.argv[3].split()
AREA = {"cavity": 733911, "crop": 199847}  # illuminated region, px (docs/ipr.md, docs/stb.md)
print("| case | N | ppp | method | frames | recall | ghosts | RMS mm | link precision | link recall | wall s/frame | cpu s/frame | load |")
print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
for c in cases:
    rig, n = c.split(":")
    name = f"{rig}_{n}"
    ppp = f"{int(n) / AREA[rig]:.4f}" if rig in AREA else "-"
    for m in methods:
        f = os.path.join(work, name, f"score_{m}.json")
        if not os.path.exists(f):
            continue
        s = json.load(open(f))["scores"]
        wall, user, sys_ = map(float, open(os.path.join(work, name, m + ".time")).read().split()[-3:])
        nf = s["frames"]
        load = open(os.path.join(work, name, m + ".load")).read().split()[0]
        l = s.get("links")
        lp = f"{l['precision']:.3f}" if l else "-"
        lr = f"{l['recall']:.3f}" if l else "-"
        extra = ""
        if m.startswith("stb"):
            rows = [r.split(",") for r in open(os.path.join(work, name, m, "stb_frames.csv")).read().split("\n")[1:] if r]
            init = [float(r[10]) for r in rows if r[7] == "1"]
            conv = [float(r[10]) for r in rows if r[7] == "0"]
            med = lambda v: sorted(v)[len(v) // 2] if v else float("nan")
            extra = f" (init {med(init):.2f}, converged {med(conv):.2f})"
        print(f"| {rig} | {n} | {ppp} | {m} | {nf} | {s['recall']:.3f} | {s['ghost_fraction']:.3f} | "
              f"{s['rms_mm']:.3f} | {lp} | {lr} | {wall / nf:.2f}{extra} | {(user + sys_) / nf:.2f} | {load} |")
PY
echo "wall/cpu s per frame: the whole command (image reading, all stages) / frames scored;"
echo "STB init/converged: median wall of its full-IPR and residual-IPR frames (stb_frames.csv)."
