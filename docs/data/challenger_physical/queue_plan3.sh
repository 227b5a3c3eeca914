#!/bin/bash
cd /work/wt/issue-28
export PYTHONPATH=.
while kill -0 $(cat runs/physical/plan2.pid) 2>/dev/null; do sleep 5; done
echo "$(date -u +%T) start hybrid1_s1" >> runs/physical/queue.log
nice -n 19 python train.py --algo dagger --teacher nmpc --labels 64800 \
  --scenario agents/data/physical_distribution.yaml --seed 1 --n-envs 9 --history 8 \
  --design physical --out runs/physical --name hybrid1_s1 --no-progress \
  --hyperparams 'design_kwargs={scale: 5.0}' eval_episodes=16 eval_every=2 resume=true \
  oracle_max_delay=1 > runs/physical/hybrid1_s1.log 2>&1
echo "$(date -u +%T) end hybrid1_s1 rc=$?" >> runs/physical/queue.log
echo "$(date -u +%T) start eval d" >> runs/physical/queue.log
nice -n 19 python -m agents.physical_report --policies runs/physical/hybrid1_s1/best \
  --episodes 32 --plants 48 --out runs/physical/validation.json \
  --gap runs/physical/hybrid1_s0/best nmpc > runs/physical/eval_d.log 2>&1
echo "$(date -u +%T) end eval d rc=$?" >> runs/physical/queue.log
