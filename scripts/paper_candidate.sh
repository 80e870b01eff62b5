#!/bin/bash
# Train one network candidate on the paper profile's objects protocol and keep its train stage report
# (docs/model.md "Changes tried"; the rule there decides).  Run from a checkout whose data/ holds the paper
# profile's simulation (objects, grasps):
#
#   scripts/paper_candidate.sh NAME "WHAT CHANGED" override...     e.g.
#   scripts/paper_candidate.sh crop64 "gripper-frame occupancy crop, 64 wide" model.crop_dim=64
#
# writes reports/paper/learn/tried/NAME/{train.json,change.json}; the test split is never read.
set -euo pipefail
name=$1; change=$2; shift 2
py=${BAKGRASP_PYTHON:-.venv/bin/python}
$py -m bakgrasp.config compose profile=paper shard.split=objects tracking.enabled=false "$@" --out params.yaml
stages/py stages/shard.py
stages/py stages/train.py
out=reports/paper/learn/tried/$name
mkdir -p "$out"
cp reports/train.json "$out/train.json"
$py - "$out/change.json" "$name" "$change" "$@" <<'PY'
import json, shlex, sys
path, name, change, *overrides = sys.argv[1:]
command = shlex.join(["scripts/paper_candidate.sh", name, change, *overrides])
body = {"name": name, "change": change, "overrides": overrides, "protocol": "objects", "command": command}
open(path, "w").write(json.dumps(body, indent=1) + "\n")
PY
echo "kept in $out"
