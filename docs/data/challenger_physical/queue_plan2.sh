#!/bin/bash
# the rest of the session's long jobs, one at a time (nice 19); written whole before it starts
cd /work/wt/issue-28
export PYTHONPATH=.
ev() {  # label, then physical_report arguments
  echo "$(date -u +%T) start eval $1" >> runs/physical/queue.log
  local label=$1; shift
  nice -n 19 python -m agents.physical_report "$@" --out runs/physical/validation.json \
    >> runs/physical/eval_$label.log 2>&1
  echo "$(date -u +%T) end eval $label rc=$?" >> runs/physical/queue.log
}
train() {  # name teacher seed design [hyperparams...]
  local name=$1 teacher=$2 seed=$3 design=$4; shift 4
  echo "$(date -u +%T) start $name" >> runs/physical/queue.log
  nice -n 19 python train.py --algo dagger --teacher $teacher --labels 64800 \
    --scenario agents/data/physical_distribution.yaml --seed $seed --n-envs 9 --history 8 \
    --design $design --out runs/physical --name $name --no-progress \
    --hyperparams 'design_kwargs={scale: 5.0}' eval_episodes=16 eval_every=2 resume=true "$@" \
    > runs/physical/$name.log 2>&1
  echo "$(date -u +%T) end $name rc=$?" >> runs/physical/queue.log
}
train nmpc_s1 nmpc 1 physical
train est_nmpc_s0 nmpc 0 estimator
ev b --policies runs/physical/nmpc_s1/best runs/physical/est_nmpc_s0/best --episodes 32 \
  --plants 48 --gap runs/physical/nmpc_s0/best nmpc --gap runs/physical/oracle_s0/best \
  nmpc_oracle --gap runs/physical/est_nmpc_s0/best nmpc
if [ "$(date -u +%H%M)" -lt 1840 ]; then
  train hybrid1_s0 nmpc 0 physical oracle_max_delay=1
  ev c --policies runs/physical/hybrid1_s0/best --episodes 32 --plants 48
fi
