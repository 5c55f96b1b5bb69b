#!/usr/bin/env bash
# gpu-dry-run.sh: prove here, on lavapipe, that the pack runs on a machine that has nothing of
# this one: scripts/gpu-check.sh is run from a copy of the pack in a fresh folder, under `env -i`
# (PATH limited to the system's folders, no HOME, no cargo, no build tree in any variable), with
# the pack's own Vulkan loader, under strace; then
#   1. every file the check and its children opened, executed or looked up (strace's file
#      syscalls, successful or not) is inside the fresh folder or a system folder (/usr, /lib,
#      /lib64, /etc, /proc, /sys, /dev, /bin, /sbin, /run): a read of the build tree, of target/,
#      of a home directory or of anything else fails the dry run, with the paths;
#   2. the check passed in quick mode within its budget and left at most 8 files in $OUT: the
#      summary, the logs' tarball and the benchmark JSON. On a GPU the quick mode's budget is
#      170 s; lavapipe on this shared 2-core host needs 90-150 s for the GPU tests alone, so the
#      dry run gives the test step GRANHCS_DRY_RUN_TESTS_S (240 s) and the whole check
#      GRANHCS_DRY_RUN_BUDGET_S (330 s), and checks that the check kept to that budget;
#   3. its stdout's last 12 000 characters hold the summary's verdict lines and every failing
#      test's name;
#   4. run again with software adapters refused (as on a GPU machine whose driver did not load),
#      it prints the loader diagnostics, runs no test and exits 1.
#
# Usage: bash scripts/gpu-dry-run.sh [PACK_DIR]     (default: build one with scripts/gpu-pack.sh)
#
# Exit status 0 when all four hold. See docs/gpu-check.md.
set -euo pipefail
case "${1:-}" in -h | --help) sed -n '2,/^set -[eu]*o pipefail/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;; esac

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
if [[ $# -ge 1 ]]; then
    src_pack="$(cd "$1" && pwd)"
else
    src_pack="$(cd "$root" && bash scripts/gpu-pack.sh "$(mktemp -d /tmp/gpu-pack.XXXXXX)/pack" | tail -n 1)"
fi
command -v strace >/dev/null || {
    echo "gpu-dry-run: strace is needed for the audit (apt-get install strace)" >&2
    exit 2
}
fresh="$(mktemp -d /tmp/gpu-dry-run.XXXXXX)"
cp -a "$src_pack" "$fresh/pack"
mkdir -p "$fresh/out" "$fresh/tmp" "$fresh/out-nohw"
fail=0
bad() {
    echo "gpu-dry-run: FAIL: $*" >&2
    fail=1
}

# The stripped environment: what a bare machine's shell would have, and nothing pointing here.
stripped=(env -i PATH=/usr/bin:/bin:/usr/sbin:/sbin TMPDIR="$fresh/tmp" LANG=C.UTF-8)

echo "gpu-dry-run: quick check of $fresh/pack under env -i and strace" >&2
cd "$fresh"
budget=${GRANHCS_DRY_RUN_BUDGET_S:-330}
t0=$SECONDS
rc=0
"${stripped[@]}" OUT="$fresh/out" GRANHCS_CHECK_MODE=quick GRANHCS_CHECK_LOADER=private \
    GRANHCS_CHECK_ALLOW_SOFTWARE=1 GRANHCS_CHECK_BUDGET_S="$budget" \
    GRANHCS_CHECK_TESTS_S="${GRANHCS_DRY_RUN_TESTS_S:-240}" \
    strace -f -qq --seccomp-bpf -e trace=%file -o "$fresh/trace" \
    bash "$fresh/pack/gpu-check.sh" "$fresh/pack" >"$fresh/stdout" 2>"$fresh/stderr" || rc=$?
elapsed=$((SECONDS - t0))
echo "gpu-dry-run: the check exited $rc after $elapsed s" >&2

# 0. Statically: no test resolves a build-time path itself (tests/all/common.rs is the one place
# that does, each behind a variable the check sets), so a test the quick filter leaves out cannot
# read the build tree on the GPU machine either.
if grep -rn 'env!("CARGO_\(BIN_EXE\|MANIFEST_DIR\|TARGET_TMPDIR\)' "$root/tests" | grep -v 'tests/all/common.rs'; then
    bad "the tests above resolve a build-time path themselves instead of through tests/all/common.rs"
fi

# 1. The audit. Every path argument of a file syscall: the first quoted string after the call.
# (The bare folders /, /tmp and /selinux are looked up by the C library and the shell; nothing
# under /tmp but the fresh folder is allowed.)
allowed="^($fresh|/usr|/lib|/lib64|/etc|/proc|/sys|/dev|/bin|/sbin|/run)(/|\$)|^/(tmp|selinux)?\$"
grep -o '[a-z0-9_]*([^"]*"[^"]*"' "$fresh/trace" | sed 's/^[^"]*"//; s/"$//' | grep '^/' |
    sort -u >"$fresh/paths"
grep -Ev "$allowed" "$fresh/paths" >"$fresh/outside" || true
if [[ -s "$fresh/outside" ]]; then
    bad "the check touched $(wc -l <"$fresh/outside") paths outside the pack and the system folders:"
    head -n 40 "$fresh/outside" | sed 's/^/  /' >&2
fi
for p in "$root" "$root/target" "${HOME:-/root}"; do
    if grep -q "^$p\(/\|$\)" "$fresh/paths"; then bad "the check looked at $p"; fi
done
echo "gpu-dry-run: audit: $(wc -l <"$fresh/paths") distinct paths, $(wc -l <"$fresh/outside") outside" >&2

# 2. The verdict, the budget and what came back.
((rc == 0)) || bad "the quick check exited $rc (summary below)"
((elapsed <= budget + 15)) || bad "the quick check took $elapsed s, over its $budget s budget"
grep -q "^mode: quick (budget $budget s)" "$fresh/out/gpu-check-summary.txt" || bad "the summary does not name quick mode"
files="$(find "$fresh/out" -type f | wc -l)"
((files <= 8)) || bad "$files files in \$OUT (at most 8)"
for f in gpu-check-summary.txt gpu-check-logs.tar.gz gpu-check-bench.json; do
    [[ -s "$fresh/out/$f" ]] || bad "\$OUT/$f is missing or empty"
done
grep -q '"particle_steps_per_s": [0-9]' "$fresh/out/gpu-check-bench.json" ||
    bad "no figure in gpu-check-bench.json"
tar -tzf "$fresh/out/gpu-check-logs.tar.gz" | grep -q 'logs/tests.log' || bad "no tests.log in the tarball"

# 3. The end of stdout: the verdict lines and every failing test's name.
tail -c 12000 "$fresh/stdout" >"$fresh/stdout-tail"
for key in "failed steps:" "elapsed:" "failing tests:" "tests:" "particle_steps_per_s"; do
    grep -q "$key" "$fresh/stdout-tail" || bad "'$key' is not in the last 12 000 characters of stdout"
done
while IFS= read -r t; do
    grep -qF "$t" "$fresh/stdout-tail" || bad "failing test '$t' is not in the last 12 000 characters"
done < <(sed -n 's/^  FAILED //p' "$fresh/out/gpu-check-summary.txt")

# 4. No hardware adapter: diagnostics instead of tests.
rc2=0
"${stripped[@]}" OUT="$fresh/out-nohw" GRANHCS_CHECK_MODE=quick GRANHCS_CHECK_LOADER=private \
    bash "$fresh/pack/gpu-check.sh" "$fresh/pack" >"$fresh/stdout-nohw" 2>&1 || rc2=$?
((rc2 == 1)) || bad "without a hardware adapter the check exited $rc2, not 1"
for key in "no hardware adapter" "ICD files found" "VK_LOADER_DEBUG" "libvulkan.so.1" "not run"; do
    grep -q "$key" "$fresh/stdout-nohw" || bad "the no-adapter diagnostics lack '$key'"
done
tar -tzf "$fresh/out-nohw/gpu-check-logs.tar.gz" | grep -q 'logs/tests.log' &&
    bad "tests ran although no hardware adapter appeared"

echo "---- summary of the quick check (stdout tail) ----" >&2
tail -n 40 "$fresh/stdout" >&2
if ((fail == 0)); then
    echo "gpu-dry-run: PASS ($elapsed s; audit clean; $files files in OUT; diagnostics without an adapter; folder $fresh)" >&2
else
    echo "gpu-dry-run: FAILED (folder $fresh kept: trace, paths, outside, stdout)" >&2
fi
exit "$fail"
