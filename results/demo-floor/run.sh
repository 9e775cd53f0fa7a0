#!/bin/bash
# the main command's chain on the floored kappa-4.5 reference: templates, subjects, and omega of the subjects on its banks
set -e
cd /work/main
export OMP_NUM_THREADS=1 MUJOCO_GL=egl
S=/work/venv/bin/squatsim
R=results/optimal-stochastic-floor
D=runs/demo-floor
while pgrep -f test200.sh > /dev/null; do sleep 10; done
[ -f $D/templates/manifest.json ] || $S optimal templates --noisy $R --out $D/templates
[ -f $D/subjects/truth.csv ] || $S sim subjects --noisy $R --out $D/subjects
$S irl human $D/subjects/subject0*.csv --templates $D/templates --bank runs/noisy-bank-floor/train/bank-200-obs10.npz \
  --bank runs/noisy-bank-floor/endpoints/bank-40-obs10.npz --truth $D/subjects/truth.csv --out $D/human
