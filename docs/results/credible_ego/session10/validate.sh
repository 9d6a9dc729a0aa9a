#!/bin/bash
# issue 16 final validation on held-out seeds 300-399 (never used for tuning)
# usage: validate16.sh WORKTREE OUTDIR
set -e
WT=$1; OUT=$2
cd $WT
PY="/work/main/.venv/bin/python -c 'from sim.cli.app import main; main()'"
run() { PYTHONPATH=$WT /work/main/.venv/bin/python -c "from sim.cli.app import main; raise SystemExit(main())" sweep sumo_cross "$@"; }
run --levels 0 --seeds 100 --first-seed 300 --policies ungated,fallback --workers 2 --share-warmup --end-after-cleared-s 5 --out $OUT/l0 > $OUT/l0.log 2>&1
run --levels 1 --seeds 100 --first-seed 300 --policies ungated --workers 2 --end-after-cleared-s 5 --out $OUT/l1u > $OUT/l1u.log 2>&1
echo done > $OUT/DONE
