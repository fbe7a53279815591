#!/bin/bash
# R=1 x 2 threads against R=2 x 1 thread, alternated; prints one JSON summary per run.
cd "$(dirname "$0")/.."
[ "$(id -u)" -ne 0 ] || export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
DS="--scene deepsea --variant paper --size 64 --method ige --env-steps 2000000 --envs 1024 --evals 2 --quiet --checkpoint-every 0"
RO="--scene roman --arm kinematic --case 7 --noise-cm 0.5 --method ige --env-steps 2048 --envs 64 --eval-envs 2 --evals 1 --quiet"
for rep in 1 2; do
  for what in DS RO; do
    args=${!what}
    rm -rf /tmp/mb1 /tmp/mb2
    s1=$(build/ige train $args --threads 2 --out /tmp/mb1 | tail -1)
    s2=$(mpirun -np 2 --oversubscribe --bind-to none build/ige train $args --threads 1 --out /tmp/mb2 | tail -1)
    echo "$what rep$rep R1T2 $s1"
    echo "$what rep$rep R2T1 $s2"
    cut -d, -f1,4- /tmp/mb1/metrics.csv | md5sum; cut -d, -f1,4- /tmp/mb2/metrics.csv | md5sum
  done
done
