#!/bin/bash
# usage: sim.sh NAME 'JSON overrides'
cd /work/wt/height
PERSON_OVERRIDES="$2" .venv/bin/python experiments_height/run_with.py experiment 2 --trial ../shared/data/walk_subject11/coordinates.sto --subject ../shared/data/walk_subject11/subject_walk_armless.osim --out /tmp/height/$1 > /tmp/height/$1.log 2>&1
.venv/bin/gaitlab validate /tmp/height/$1 --grf ../shared/data/walk_subject11/grf_walk.mot --id ../shared/data/walk_subject11/inverse_dynamics.sto --window 0.55 1.70 >> /tmp/height/$1.log 2>&1
.venv/bin/python experiments_height/summary.py /tmp/height/$1 > /tmp/height/$1.sum
