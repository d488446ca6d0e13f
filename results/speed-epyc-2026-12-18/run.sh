#!/bin/bash
# One script, back to back, nothing else running: LIGGGHTS 3.8 beside reposelab on this machine.
set -x
cd /tmp/speed
cp /work/shared/peers/liggghts/in.aor /work/shared/peers/liggghts/aor_analysis.py .
python3 /work/shared/peers/liggghts/make_cylinder_stl.py cylinder.stl 0.010 0.0002 0.090 60 0.002
R=/work/main/.venv/bin/reposelab
lscpu | grep -E "Model name|^CPU\(s\)"
/usr/bin/time -f "liggghts1 wall %e s" liggghts -in in.aor -var rf cdt -var N 4000 -var tag cdt1 -log log1 > l1.out
/usr/bin/time -f "reposelab1 wall %e s" $R bench aor --n 4000 --threads 1 --rolling relative --json > r1.json
/usr/bin/time -f "liggghts2 wall %e s" mpirun --allow-run-as-root -np 2 liggghts -in in.aor -var rf cdt -var N 4000 -var tag cdt2 -log log2 > l2.out
/usr/bin/time -f "reposelab2 wall %e s" $R bench aor --n 4000 --threads 2 --rolling relative --json > r2.json
$R bench pile --n 2000 --steps 20000 --threads 1 --json > p2k.json
$R bench pile --n 20000 --steps 2000 --threads 1 --json > p20k1.json
$R bench pile --n 20000 --steps 2000 --threads 2 --json > p20k2.json
$R bench pile --n 200000 --steps 1000 --threads 1 --json > p200k.json
python3 aor_analysis.py final_cdt1.dump > a1.txt 2>&1
python3 -c "import numba; print('numba layer', numba.threading_layer())" 2>&1
echo ALLDONE
