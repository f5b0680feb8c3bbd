#!/usr/bin/env bash
# Bit-identical results across a change: the default evaluations on both engines and three terrains,
# a K_E 6 optimization, and the same killed (SIGKILL) at its 5th point and resumed, from CHECKOUT
# (its package and plugins), into OUT; OUT/golden.json holds the speeds, trials, model best and
# confirmation. Run it for two checkouts and compare the two golden.json files as JSON.
#   benchmarks/same_results.sh CHECKOUT OUT [MODULE:Class.method the kill counts calls of]
# EXTRA: overrides for the optimizations (EXTRA=optimizer=matlab: the default before the incumbent changed).
set -u
C=$1; OUT=$2; KILL=${3:-allibot.env.experiment:Experiment.evaluate_point}  # before 2ae6ba3+1: allibot.experiment:...
export PYTHONPATH=$C:$C/plugins MPLBACKEND=Agg
mkdir -p $OUT; cd $OUT
for b in mujoco pybullet; do
  for t in rough slip water; do
    g=trot; [ $t = water ] && g=anguilliform
    python -m allibot mode=evaluate backend=$b terrain=$t gait=$g hydra.run.dir=$OUT/eval_${b}_$t > $OUT/eval_${b}_$t.out 2>&1
  done
done
X=${EXTRA:-}
python -m allibot optimizer.max_evaluations=6 seed=0 $X hydra.run.dir=$OUT/opt > $OUT/opt.out 2>&1
python $C/tests/crash_runner.py $KILL 5 kill -- optimizer.max_evaluations=6 seed=0 $X hydra.run.dir=$OUT/res > $OUT/res1.out 2>&1
python -m allibot resume=$OUT/res > $OUT/res2.out 2>&1
python - "$OUT" <<'PY'
import json,sys,pathlib
out=pathlib.Path(sys.argv[1]); g={}
for d in sorted(out.iterdir()):
    f=d/"result.json"
    if d.is_dir() and f.exists():
        r=json.loads(f.read_text())
        if r["mode"]=="evaluate": g[d.name]=r["speeds_cm_s"]
        else:
            g[d.name]={"baseline":r["baseline"]["speeds_cm_s"],"trials":[(t["index"],t["params"],t["speeds_cm_s"],t["status"]) for t in r["trials"]],
                       "best_model":r.get("best_model"),"confirmation":(r.get("confirmation") or {}).get("speeds_cm_s")}
(out/"golden.json").write_text(json.dumps(g,indent=1,sort_keys=True))
print(json.dumps(g)[:3000])
PY
