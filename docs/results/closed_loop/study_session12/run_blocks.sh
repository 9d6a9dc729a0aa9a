#!/usr/bin/env bash
# Issue 17's five blocks of session 12's preregistered study, one after another; each sweep
# folder resumes, so this script can be started again after an interruption.
#
#   cd <a checkout at bba44e3>/docs/results/closed_loop/study_session12 && ./run_blocks.sh
#
# PYTHON: run the checkout's CLI with this interpreter (PYTHONPATH at the checkout), e.g. a
# worktree without its own venv; default: the `predguard` on PATH.
set -euo pipefail
cd "$(dirname "$0")"
pg() {
    if [[ -n "${PYTHON:-}" ]]; then
        "$PYTHON" -c "from sim.cli.app import main; raise SystemExit(main())" "$@"
    else
        predguard "$@"
    fi
}
POLICIES=ungated,gated:TE,task:TE,gated:FPE_z,fallback,oracle,random:spell=gated:TE
COMMON=(sumo_cross --levels 1 --seeds 300 --first-seed 700 --policies "$POLICIES"
        --workers 2 --share-warmup --end-after-cleared-s 5)
pg sweep "${COMMON[@]}" --out sweep
for axis in behavior sensing composition demand; do
    pg sweep "${COMMON[@]}" --shift-axes "$axis" --out "sweep_$axis"
done
