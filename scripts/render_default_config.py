"""Rewrite config/default.yaml with its comments generated from the code's declarations.

``python scripts/render_default_config.py [--check] [FILE]``: the keys and values are
FILE's own (default: config/default.yaml); every comment comes from the field help in
vlaskills/config.py, the backends' descriptions and their params' help
(:mod:`vlaskills.config_yaml`). ``--check`` changes nothing and exits 1 when FILE
differs from what would be written.
"""

import argparse
import sys
from pathlib import Path

import yaml

from vlaskills.config import default_config_path
from vlaskills.config_yaml import render

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("file", nargs="?", default=str(default_config_path()))
parser.add_argument("--check", action="store_true", help="only compare; exit 1 on a difference")
args = parser.parse_args()
path = Path(args.file)
text = path.read_text()
rendered = render(yaml.safe_load(text))
if args.check:
    if rendered != text:
        print(f"{path} differs from its generated form: run {sys.argv[0]} {path}", file=sys.stderr)
        sys.exit(1)
    sys.exit(0)
path.write_text(rendered)
print(f"wrote {path}")
