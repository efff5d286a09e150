"""Run the CLI with PersonSettings overrides from the env var PERSON_OVERRIDES (JSON)."""
import os, sys, json
from dataclasses import replace
import gaitlab.experiments.replay_setup as rs
rs.PERSON = replace(rs.PersonSettings(), **json.loads(os.environ.get("PERSON_OVERRIDES", "{}")))
from gaitlab.cli import main
sys.exit(main(sys.argv[1:]))
