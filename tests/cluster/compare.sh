# compare A B: every run's scene, frames and snapshots of study A are byte-identical to B's,
# and so is the analysis (with each study's own directory replaced by one name).
compare() {
    local a="$1" b="$2" name f
    for run in "$a"/runs/*/; do
        name=$(basename "$run")
        for f in scene.toml frames.mtrj snapshots.mtrj; do
            cmp "$a/runs/$name/$f" "$b/runs/$name/$f" || { echo "FAIL: runs/$name/$f differs" >&2; return 1; }
        done
    done
    python3 - "$a" "$b" <<'PY'
import sys
a, b = sys.argv[1], sys.argv[2]
ja = open(f"{a}/analysis/analysis.json").read().replace(a, "STUDY")
jb = open(f"{b}/analysis/analysis.json").read().replace(b, "STUDY")
if ja != jb:
    sys.exit("FAIL: analysis/analysis.json differs")
PY
    echo "identical: scenes, frames and snapshots of $(ls "$a/runs" | wc -l) runs, and analysis.json"
}
