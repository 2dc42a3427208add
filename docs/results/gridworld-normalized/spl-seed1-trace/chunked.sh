#!/bin/bash
# usage: chunked.sh OUT SEED CHUNK TOTAL [train args...]
out=$1; seed=$2; chunk=$3; total=$4; shift 4
B=/work/diag/q
$B train --config /work/main/configs/gridworld/spl.toml --seed $seed --episodes $chunk --quiet --out $out "$@" --set run.checkpoint_interval=$chunk
e=$chunk
while true; do
  echo "== $e $(tail -1 $out/episodes.csv)" >> $out.trace
  $B quantiles --run $out --obs 0.5,0 --ends --taus 6 >> $out.trace
  [ $e -ge $total ] && break
  e=$((e+chunk))
  $B train --resume --quiet --episodes $e --out $out
done
