#!/bin/bash
# usage: probe.sh METHOD SEED RANDOM_STEPS EPISODES
B=${SPLINERL:-splinerl}
$B train --config configs/gridworld/$1.toml --seed $2 --episodes $4 --quiet \
  --set exploration.random_steps=$3 --out $1-seed$2-random$3 > $1-seed$2-random$3.log 2>&1
